# CoinRun's policies with the augmentation drawn afresh for every window at every step (the
# paper's way, appendix A): the frozen encoder then reads each augmented frame, about 6x the
# cost of a step on a CPU (bench/RESULTS.md, "Augmented copies of the patch tokens"); the
# default configs read 4 augmented copies cached by `arp label` instead. For a GPU:
#   arp fit --config configs/tasks/coinrun/fit.yaml --config configs/methods/arp_dt.yaml \
#     --config configs/tasks/coinrun/augment.yaml --config configs/tasks/coinrun/online_augment.yaml
data:
  init_args:
    features: null
