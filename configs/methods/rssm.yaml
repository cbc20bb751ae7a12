# The RSSM baseline (MV-MWM-like, section 4.2): the world-model policy of
# configs/methods/arp_rssm.yaml with neither R_t in the posterior nor a return decoder.
#   arp fit --config configs/tasks/pickup_cup/fit.yaml --config configs/methods/rssm.yaml
#   arp evaluate --config configs/tasks/pickup_cup/evaluate.yaml --ckpt runs/tensorboard/<version>/checkpoints/last.ckpt
# It keeps data.label, as the BC baseline does: evaluation then measures (and plots) the
# online reward too, though the policy never sees it.
# Issue 15, with the Gaussian latents and action weight of arp_rssm.yaml at its CPU scale (1000
# demos, 12 epochs, seed 0, 50 rollouts): train-region success 1.00, test 0.00, as ARP-RSSM
# (the shipped categorical settings at 100 demos: 0.06 and 0.00).
model:
  class_path: arp_lightning.models.arp_rssm.ARPRSSM
  init_args:
    conditioning: none
    rssm:
      deter: 256
      latent: gaussian        # as configs/methods/arp_rssm.yaml (issue 15)
      groups: 32
      classes: 16
      min_std: 0.1
      hidden: 256
    vision:
      depth: 32
      keypoints: 0            # as configs/methods/arp_rssm.yaml
    objective:
      beta: 1.0
      kl_balance: 0.8
      free_nats: 1.0
      action_weight: 1000.0   # as configs/methods/arp_rssm.yaml (issue 15)
    optim:
      lr: 0.0003
      weight_decay: 0.0
      warmup_steps: 100
data:
  init_args:
    label: arp
    features: null
    # the paper's colour jitter (appendix D), one draw per window, on the frames the world
    # model reads and reconstructs; no rotation (CoinRun's), and a hue shift of at most 18
    # degrees keeps the red cup apart from the distractors' colours
    augment: {brightness: 0.3, contrast: 0.3, saturation: 0.3, hue: 0.05, degrees: 0.0}
    context_length: 8         # and frame_stack: the model's too (arp fit links them)
    frame_stack: 1
    batch_size: 16
