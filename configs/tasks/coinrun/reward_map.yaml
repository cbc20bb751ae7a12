# CoinRun and CoinRun-bluegem: rewards along the exact expert's episodes on fresh levels, and
# per episode the Spearman of reward against minus the steps left (the progress figure).
#   arp reward-map --config configs/tasks/coinrun/reward_map.yaml
envs:
  - arp/CoinRun-train-v0
  - arp/CoinRun-test-v0
  - arp/CoinRunBluegem-test-v0
levels: 100
encoder:
  name: mini_clip           # the shipped mini-CLIP
reward:
  name: cosine
  scale: 100.0
instruction: null           # null: each env's instruction
expert: coinrun_planner
out_dir: runs/coinrun/reward_map
plot_levels: 6
