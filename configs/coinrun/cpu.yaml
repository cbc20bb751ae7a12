# CoinRun methods on a CPU: train on the patch tokens `arp label` cached (configs/coinrun/label.yaml)
# instead of running the frozen encoder on augmented frames at every step, so without the
# paper's augmentation (about 100x fewer encoder passes).
#   arp fit --config configs/coinrun/arp_dt.yaml --config configs/coinrun/cpu.yaml
data:
  init_args:
    features: mini_clip_patches
    augment: null
