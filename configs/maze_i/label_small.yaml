# Maze I at the small CPU scale of configs/maze_i/data_small.yaml:
#   arp label --config configs/maze_i/label.yaml --config configs/maze_i/label_small.yaml
stores:
  - data/maze_i_small/train.h5
  - data/maze_i_small/val.h5
  - data/maze_i_small/test.h5
report_dir: runs/maze_i_small/label
