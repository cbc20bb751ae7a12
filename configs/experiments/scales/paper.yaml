# The paper's scale (section 4.1, appendix A): the data configs' demonstrations (500 CoinRun,
# 1000 Maze), 50 training epochs, 20 fine-tuning epochs, 100 evaluation episodes per env.
#   arp experiment --config configs/experiments/<name>.yaml --config configs/experiments/scales/paper.yaml
# Meant for a GPU machine (the experiment files say accelerator: auto); raise jobs to the
# number of fits one GPU holds side by side: --jobs 8.
scale: paper                    # outputs in <out_dir>/paper, stores in <data_dir>/paper,
                                # records and report in <ledger_dir>/paper
episodes: null                  # null: each data config's own (the paper's) counts
finetune_epochs: 20
max_epochs: 50
max_steps: null                 # or a budget of optimizer steps per fit instead of epochs
eval_episodes: 100
eval_batch_size: 100
reward_map_levels: 100
jobs: 4
torch_threads: 2
