# ARP-RSSM (paper, appendix A "RSSM-based policy", section 4.2): an RSSM whose
# posterior q(s_t | s_{t-1}, a_{t-1}, o_t, R_t) sees the multimodal return; decoders for o_t
# and R_t, prior p(s_t | s_{t-1}, a_{t-1}), policy p(a_t | s_t) over the keypoint action
# (dx, dy, dz, gripper); loss = NLL(o) + NLL(R) + NLL(a*) + beta * KL(q || p).
# Its settings are Pick Up Cup's (configs/tasks/maze_i/arp_rssm.yaml: Maze's, discrete actions):
#   arp collect --config configs/tasks/pickup_cup/data.yaml
#   arp label --config configs/tasks/pickup_cup/label.yaml
#   arp fit --config configs/tasks/pickup_cup/fit.yaml --config configs/methods/arp_rssm.yaml
#   arp evaluate --config configs/tasks/pickup_cup/evaluate.yaml --ckpt runs/tensorboard/<version>/checkpoints/last.ckpt
# The paper names no RSSM sizes; these follow DreamerV2 (KL balancing 0.8, free nats 1)
# scaled down for CPU. Windows of 8 steps hold a whole expert episode (at most 6 keypoints),
# so every window starts at o_0, as deployment does.
# Issue 15: only the first keypoint (dx, dy) depends on the level, and a grasp needs it within
# about 2 cm (x) / 3 cm (y); with DreamerV2's categorical latents the posterior of o_0 collapsed
# to one saturated code (entropy 0, 1 distinct z_0 over 100 demos), the policy predicted the
# mean first move (10 / 11 cm RMS error) and train-region success was 0.12. Gaussian latents
# (PlaNet's RSSM, the appendix's citation) and the action NLL at weight 1000 (the NLL of a
# Gaussian policy with std 1 / sqrt(1000) = 0.03 action units = 1 cm) give 1.1 / 1.0 cm on
# training episodes (2.4 / 2.9 cm on held-out levels) and 0.48 train-region success after
# --trainer.max_epochs 40 on these 100 demos (50 rollouts; Gaussian latents at action weight
# 1: 0.00; categorical ones at 1000: collapsed). CPU scale of issue 15, 1000 demos on the
# training levels:
#   arp collect --config configs/tasks/pickup_cup/data_cpu.yaml   (then label as it says)
#   arp fit --config configs/tasks/pickup_cup/fit.yaml --config configs/methods/arp_rssm.yaml --trainer.max_epochs 12 \
#     --data.init_args.train data/pickup_cup_cpu/train.h5 --data.init_args.val data/pickup_cup_cpu/val.h5
# gives 0.5 / 0.3 cm (0.7 / 0.7 cm held out) and train-region success 1.00, test 0.00 (cup
# in the unseen 20%: the first move is 22 cm off), one seed, 50 rollouts, a 1625 s fit on
# one thread of a shared 2-core CPU (its epoch-3 checkpoint already scored 0.90); seeds 1 and
# 2 with --trainer.max_epochs 5: train 1.00 and 0.92, test 0.00 (with 3 epochs: 0.74, 0.46).
model:
  class_path: arp_lightning.models.arp_rssm.ARPRSSM
  init_args:
    conditioning: return      # the actions (Box(4): dx, dy, dz, gripper) are the store's
    rssm:
      deter: 256              # DreamerV2: 600
      latent: gaussian        # PlaNet's Gaussian z_t; categorical (DreamerV2) collapses here
      groups: 32              # 32 Gaussian dims (PlaNet: 30); classes unused
      classes: 16
      min_std: 0.1            # DreamerV1's std floor
      hidden: 256
      return_embed: 32
    vision:
      depth: 32               # DreamerV2: 48
      keypoints: 0            # spatial-softmax keypoints: 16 fixed y, not x, on the test region (RESULTS)
    objective:
      beta: 1.0               # paper: beta * KL
      kl_balance: 0.8         # DreamerV2
      free_nats: 1.0          # DreamerV2
      return_weight: 1.0      # paper: all NLL terms weighted 1
      action_weight: 1000.0   # = 1 / std^2 of the action Gaussian (std 0.03 = 1 cm); at 1 the
                              # action NLL (~0.06) is lost beside the pixel NLL (~16)
    optim:
      lr: 0.0003              # DreamerV2 world model (DMC)
      weight_decay: 0.0
      warmup_steps: 100
data:
  init_args:
    label: arp
    features: null            # the RSSM encodes (and reconstructs) the frames
    # the paper's colour jitter (appendix D), one draw per window, on the frames the world
    # model reads and reconstructs; no rotation (CoinRun's), and a hue shift of at most 18
    # degrees keeps the red cup apart from the distractors' colours
    augment: {brightness: 0.3, contrast: 0.3, saturation: 0.3, hue: 0.05, degrees: 0.0}
    context_length: 8         # and frame_stack: the model's too (arp fit links them)
    frame_stack: 1
    batch_size: 16
