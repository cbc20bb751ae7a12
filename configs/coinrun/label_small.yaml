# CoinRun at the small CPU scale of configs/coinrun/data_small.yaml:
#   arp label --config configs/coinrun/label.yaml --config configs/coinrun/label_small.yaml
stores:
  - data/coinrun_small/train.h5
  - data/coinrun_small/val.h5
  - data/coinrun_small/test.h5
  - data/coinrun_small/test_bluegem.h5
report_dir: runs/coinrun_small/label
