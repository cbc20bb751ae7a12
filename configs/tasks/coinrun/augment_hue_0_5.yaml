# A diagnostic overlay (issue 35, item 3), not a default: the official code's CoinRun
# policies see frames under a per-frame hue jitter of up to 0.5 (the whole colour wheel) and
# a rotation, while their rewards come from the clean frames, so colour in the policy's
# pixels is unreliable and the return is not. configs/tasks/coinrun/augment.yaml is the
# paper's jitter (hue 0.05); this is the same with the official code's hue range.
#   arp fit --config configs/tasks/coinrun/fit.yaml --config configs/methods/arp_dt.yaml \
#     --config configs/tasks/coinrun/augment_hue_0_5.yaml --model.init_args.return_loss.weight 0.01
data:
  init_args:
    augment: {brightness: 0.3, contrast: 0.3, saturation: 0.3, hue: 0.5, degrees: 5.0}
