# The `cpu` scale of every experiment file. Meant to let paper_main (3 datasets, 6 methods,
# 3 seeds) finish in about 2 hours on 2 CPU cores; with the patch-token policies the
# per-job costs measured put it at about 3 hours (bench/RESULTS.md, issue 13), mostly the
# CoinRun fits, and at 200 demos the policies do not yet learn the training levels.
#   arp experiment --config configs/experiments/<name>.yaml --config configs/experiments/scales/cpu.yaml
scale: cpu                      # outputs in <out_dir>/cpu, stores in <data_dir>/cpu, records
                                # and report in <ledger_dir>/cpu
episodes: {train: 200, val: 20, test: 10, test_bluegem: 10}
finetune_epochs: 3
max_epochs: 10
max_steps: null                 # or a budget of optimizer steps per fit instead of epochs
eval_episodes: 30               # levels per env and seed
eval_batch_size: 30
reward_map_levels: 5
jobs: 2                         # 2 cores: two jobs of one torch thread each
torch_threads: 1
