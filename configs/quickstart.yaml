# arp quickstart (make quickstart) = arp experiment on this file: Maze I end to end at a small
# CPU scale, well under 15 minutes on 2 cores with the shipped mini-CLIP. These are
# `arp quickstart`'s settings, every field of the experiment's config (`arp experiment --help`
# says what each means); copy and edit this file to change them:
#   arp quickstart --config my_quickstart.yaml     (or arp experiment --config ...)
# The paper's experiments are configs/experiments/*.yaml.
tasks:
  Maze I:
    data: configs/tasks/maze_i/data.yaml          # env, expert, splits (train / val / test env)
    fit: configs/tasks/maze_i/fit.yaml            # the trainer and DataModule of its fits
    finetune: configs/tasks/maze_i/finetune.yaml  # ARP-DT+'s encoder (VIP + IDM)
methods:
  ARP-DT: configs/methods/arp_dt.yaml
  ARP-DT+: configs/methods/arp_dt_plus.yaml      # trains on the fine-tuned encoder's label
  InstructRL: configs/methods/instructrl.yaml
only_methods: null              # or a list: run only these of the methods
only_tasks: null                # or a list: run only these of the tasks
labels: null                    # the built-in arp (frozen mini-CLIP) and arp_plus (fine-tuned)
orderings: null
title: Results
notes: ''
out_dir: runs/quickstart        # TensorBoard runs, evaluations, report.md
data_dir: data/quickstart       # trajectory stores
ledger_dir: null                # the results ledger and report.md; null: out_dir
scale: null
episodes: {train: 400, val: 20, test: 20}    # the paper: 1000 Maze demonstrations
mini_clip_checkpoint: null      # null: the shipped mini-CLIP (plugins/encoders/weights/)
seeds: [0, 1]
finetune_epochs: 2              # the paper: 20 at full scale
max_epochs: 3                   # the paper: 50; 1000 demos x 15 epochs reach 0.90 on the train
                                # env, 1000 x 5 reach 0.8, but not within 11 minutes (bench/RESULTS.md)
max_steps: null                 # or a budget of optimizer steps per fit
fit_overrides: null             # {dotted.key: value} for every fit, e.g. a learning rate
checkpoint_every: 500           # with max_steps: steps between the checkpoints a stopped fit goes on from
num_workers: 0                  # on 2 cores loading in the training process is fastest
eval_episodes: 30               # the paper: 100 per env
eval_batch_size: 30
eval_env_kwargs: null
cycle: null                     # cycle-consistency: configs/experiments/cycle_consistency.yaml
return_sweep: null              # or target-return quantiles, e.g. [0.1, 0.5, 0.9, 1.0]
return_sensitivity: 1024        # validation windows: does each ARP agent's action read R_t?
reward_map_levels: 0
accelerator: cpu
cache_dir: runs/cache/expert
jobs: 2                         # jobs at once, each its own process and log
torch_threads: 1                # per job; a job running alone uses jobs * torch_threads
launcher: local                 # or {name: submitit, ...}: the README's "On a cluster (SLURM)"
dry_run: false
report_only: false              # write the report from the records, run nothing
