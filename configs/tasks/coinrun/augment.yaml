# CoinRun's policies with the paper's augmentation (appendix A): colour jitter and a small
# rotation, one draw per window, of the frames the frozen encoder reads; read here from the 4
# augmented copies of the tokens `arp label` caches (configs/tasks/coinrun/label.yaml), so no
# encoder pass per step (configs/tasks/coinrun/online_augment.yaml draws afresh at every step).
# An overlay on a method of configs/methods/ (ARP-DT, ARP-DT+, InstructRL):
#   arp fit --config configs/tasks/coinrun/fit.yaml --config configs/methods/arp_dt.yaml \
#     --config configs/tasks/coinrun/augment.yaml --model.init_args.return_loss.weight 0.01
data:
  init_args:
    augment: {brightness: 0.3, contrast: 0.3, saturation: 0.3, hue: 0.05, degrees: 5.0}
