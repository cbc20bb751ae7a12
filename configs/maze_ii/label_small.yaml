# Maze II at the small CPU scale of configs/maze_ii/data_small.yaml:
#   arp label --config configs/maze_ii/label.yaml --config configs/maze_ii/label_small.yaml
stores:
  - data/maze_ii_small/train.h5
  - data/maze_ii_small/val.h5
  - data/maze_ii_small/test.h5
report_dir: runs/maze_ii_small/label
