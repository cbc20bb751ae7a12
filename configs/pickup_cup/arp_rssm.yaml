# ARP-RSSM on Pick Up Cup (paper, appendix A "RSSM-based policy", section 4.2): an RSSM whose
# posterior q(s_t | s_{t-1}, a_{t-1}, o_t, R_t) sees the multimodal return; decoders for o_t
# and R_t, prior p(s_t | s_{t-1}, a_{t-1}), policy p(a_t | s_t) over the keypoint action
# (dx, dy, dz, gripper); loss = NLL(o) + NLL(R) + NLL(a*) + beta * KL(q || p).
#   arp collect --config configs/pickup_cup/data.yaml
#   arp label --config configs/pickup_cup/label.yaml
#   arp fit --config configs/pickup_cup/arp_rssm.yaml
#   arp evaluate --config configs/pickup_cup/evaluate.yaml --ckpt runs/tensorboard/<version>/checkpoints/last.ckpt
# The paper names no RSSM sizes; these follow DreamerV2 (categorical latents, KL balancing
# 0.8, free nats 1) scaled down for CPU. Windows of 8 steps hold a whole expert episode
# (at most 6 keypoints), so every window starts at o_0, as deployment does.
seed_everything: 0
trainer: trainer.yaml
model:
  class_path: arp_lightning.models.arp_rssm.ARPRSSM
  init_args:
    action_type: continuous
    action_dim: 4
    conditioning: return
    context_length: 8
    frame_stack: 1
    depth: 32                 # DreamerV2: 48
    deter: 256                # DreamerV2: 600
    groups: 16                # DreamerV2: 32 x 32
    classes: 16
    hidden: 256
    return_embed: 32
    beta: 1.0                 # paper: beta * KL
    kl_balance: 0.8           # DreamerV2
    free_nats: 1.0            # DreamerV2
    return_weight: 1.0        # paper: all NLL terms weighted 1
    action_weight: 1.0
    lr: 0.0003                # DreamerV2 world model (DMC)
    weight_decay: 0.0
    warmup_steps: 100
data:
  class_path: arp_lightning.data.datamodule.TrajectoryDataModule
  init_args:
    train: data/pickup_cup/train.h5
    val: data/pickup_cup/val.h5
    label: arp
    features: null            # the RSSM encodes (and reconstructs) the frames
    context_length: 8
    frame_stack: 1
    batch_size: 16
    num_workers: 2
