# The `learn` scale: the smallest at which the policies learn their training levels on a
# 2-core CPU (issue 22; bench/RESULTS.md, "Training cost"). The data configs' demonstrations
# (the paper's 500 CoinRun / 1000 Maze), a budget of 1,200 optimizer steps of 64 windows per
# fit (4 Maze epochs, 1.5 CoinRun epochs) at 4x the paper's learning rate. Measured, ARP-DT on
# the training levels: Maze I 0.92 after 882 steps (192 CPU-s; 15 epochs at the paper's 5e-4:
# 0.93 in 925 CPU-s), CoinRun on its cached patch tokens 0.94 after 1,200 steps (316 CPU-s;
# 0.87 after 774). CoinRun's own configs (paper_main) add the paper's colour jitter and
# rotation, read from the 4 augmented copies of the patch tokens `arp label` caches (a fit
# about 190 s wall on a free core; drawn afresh at every step, the encoder on every augmented
# frame, about 2,000 CPU-s). Evaluation keeps 100 episodes per env and the paper's 500-step
# limit.
#   arp experiment --config configs/experiments/<name>.yaml --config configs/experiments/scales/learn.yaml
scale: learn                    # outputs in <out_dir>/learn, stores in <data_dir>/learn,
                                # records and report in <ledger_dir>/learn
episodes: null                  # null: each data config's own (the paper's) counts
finetune_epochs: 5              # the paper: 20
max_epochs: 50                  # unused: the step budget below decides
max_steps: 1200
checkpoint_every: 400           # a stopped fit goes on from its last 400-step checkpoint
fit_overrides:
  model.init_args.optim.lr: 0.002  # the paper: 5e-4 over 50 epochs; warmup and cosine decay kept
                                # (pickup_cup.yaml keeps the world models' 3e-4 per task)
eval_episodes: 100
eval_batch_size: 50
reward_map_levels: 20
jobs: 2                         # 2 cores: two jobs of one torch thread each
torch_threads: 1
