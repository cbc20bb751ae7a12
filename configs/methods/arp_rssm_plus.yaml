# ARP-RSSM+ (sections 3.3 and 4.2): ARP-RSSM trained on returns from the
# fine-tuned encoder (CLIP-Adapters with L_VIP + beta * L_IDM, a continuous IDM head).
#   arp fit --config configs/tasks/pickup_cup/finetune.yaml
#   arp label --config configs/tasks/pickup_cup/label.yaml --config configs/tasks/pickup_cup/label_plus.yaml
#   arp fit --config configs/tasks/pickup_cup/fit.yaml --config configs/methods/arp_rssm_plus.yaml
#   arp evaluate --config configs/tasks/pickup_cup/evaluate.yaml --ckpt runs/tensorboard/<version>/checkpoints/last.ckpt
# Only the reward changes: the label `arp_plus`, whose attributes name the adapter encoder,
# so evaluation measures online rewards with it too.
model:
  class_path: arp_lightning.models.arp_rssm.ARPRSSM
  init_args:
    conditioning: return
    rssm:
      deter: 256
      latent: gaussian        # as configs/methods/arp_rssm.yaml (issue 15)
      groups: 32
      classes: 16
      min_std: 0.1
      hidden: 256
      return_embed: 32
    vision:
      depth: 32
      keypoints: 0            # as configs/methods/arp_rssm.yaml
    objective:
      beta: 1.0
      kl_balance: 0.8
      free_nats: 1.0
      return_weight: 1.0
      action_weight: 1000.0   # as configs/methods/arp_rssm.yaml (issue 15)
    optim:
      lr: 0.0003
      weight_decay: 0.0
      warmup_steps: 100
data:
  init_args:
    label: arp_plus
    features: null
    # the paper's colour jitter (appendix D), one draw per window, on the frames the world
    # model reads and reconstructs; no rotation (CoinRun's), and a hue shift of at most 18
    # degrees keeps the red cup apart from the distractors' colours
    augment: {brightness: 0.3, contrast: 0.3, saturation: 0.3, hue: 0.05, degrees: 0.0}
    context_length: 8         # and frame_stack: the model's too (arp fit links them)
    frame_stack: 1
    batch_size: 16
