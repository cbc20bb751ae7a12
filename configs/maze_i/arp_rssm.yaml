# ARP-RSSM on Maze I (appendix A "RSSM-based policy"; the paper runs it on RLBench, this shows
# it on a Procgen-like task): discrete actions through a categorical policy head (cross
# entropy), the rest as configs/pickup_cup/arp_rssm.yaml except its latents and action weight:
# DreamerV2's categorical latents and weight 1 here (Pick Up Cup's Gaussian latents and weight
# 1000 answer its 1 cm grasp precision, issue 15; not measured on Maze).
#   arp collect --config configs/maze_i/data.yaml
#   arp label --config configs/maze_i/label.yaml
#   arp fit --config configs/maze_i/arp_rssm.yaml
#   arp evaluate --ckpt runs/tensorboard/<version>/checkpoints/last.ckpt
# Maze episodes are longer than a window: a window that starts mid-episode starts from the
# initial state, as in Dreamer's training on sequence chunks.
seed_everything: 0
trainer: trainer.yaml
model:
  class_path: arp_lightning.models.arp_rssm.ARPRSSM
  init_args:
    conditioning: return      # the actions (Discrete(15)) are the store's
    rssm:
      deter: 256
      groups: 16
      classes: 16
      hidden: 256
      return_embed: 32
    vision:
      depth: 32
    objective:
      beta: 1.0
      kl_balance: 0.8
      free_nats: 1.0
      return_weight: 1.0
      action_weight: 1.0
    optim:
      lr: 0.0003
      weight_decay: 0.0
      warmup_steps: 200
data:
  class_path: arp_lightning.data.datamodule.TrajectoryDataModule
  init_args:
    train: data/maze_i/train.h5
    val: data/maze_i/val.h5
    label: arp
    features: null            # the RSSM encodes (and reconstructs) the frames
    context_length: 32        # and frame_stack: the model's too (arp fit links them)
    frame_stack: 1
    batch_size: 16
    num_workers: 2
