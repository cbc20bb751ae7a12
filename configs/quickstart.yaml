# arp quickstart (make quickstart): Maze I end to end at a small CPU scale, well under 15 minutes
# on 2 cores with the shipped mini-CLIP. These are the stage's built-in defaults; copy and
# edit this file to change them: arp quickstart --config my_quickstart.yaml
out_dir: runs/quickstart        # TensorBoard runs, evaluations, report.md
data_dir: data/quickstart       # trajectory stores
env: arp/MazeI-train-v0
splits:
  train: {episodes: 300, seed: 0}
  val: {episodes: 20, seed: 1, start_level: 500, num_levels: 500}
  test: {env: arp/MazeI-test-v0, episodes: 20, seed: 2}
mini_clip_checkpoint: null      # null: the shipped mini-CLIP (plugins/encoders/weights/)
methods:
  ARP-DT: configs/maze_i/arp_dt.yaml
  ARP-DT+: configs/maze_i/arp_dt_plus.yaml     # trains on the fine-tuned encoder's label
  InstructRL: configs/maze_i/instructrl.yaml
finetune: configs/maze_i/finetune.yaml      # ARP-DT+'s encoder (VIP + IDM); null skips it
finetune_epochs: 3                          # the paper: 20 at full scale
seeds: [0, 1]
max_epochs: 15
num_workers: 0                  # on 2 cores loading in the training process is fastest
eval_episodes: 50               # the paper: 100 per env (arp evaluate --episodes 100)
eval_batch_size: 50
jobs: 2                         # fit/evaluate runs at once, each its own process and log
torch_threads: 1                # per job; the stages before the jobs use jobs * torch_threads
