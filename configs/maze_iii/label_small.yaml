# Maze III at the small CPU scale of configs/maze_iii/data_small.yaml:
#   arp label --config configs/maze_iii/label.yaml --config configs/maze_iii/label_small.yaml
stores:
  - data/maze_iii_small/train.h5
  - data/maze_iii_small/val.h5
  - data/maze_iii_small/test.h5
report_dir: runs/maze_iii_small/label
