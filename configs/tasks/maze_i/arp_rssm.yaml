# ARP-RSSM on Maze I (appendix A "RSSM-based policy"; the paper runs it on RLBench, this shows
# it on a Procgen-like task): an overlay on configs/methods/arp_rssm.yaml. Discrete actions
# through a categorical policy head (cross entropy); DreamerV2's categorical latents and action
# weight 1 here (Pick Up Cup's Gaussian latents and weight 1000 answer its 1 cm grasp
# precision, issue 15; not measured on Maze), no augmentation, windows of 32 steps.
#   arp collect --config configs/tasks/maze_i/data.yaml
#   arp label --config configs/tasks/maze_i/label.yaml
#   arp fit --config configs/tasks/maze_i/fit.yaml --config configs/methods/arp_rssm.yaml \
#     --config configs/tasks/maze_i/arp_rssm.yaml
#   arp evaluate --ckpt runs/tensorboard/<version>/checkpoints/last.ckpt
# Maze episodes are longer than a window: a window that starts mid-episode starts from the
# initial state, as in Dreamer's training on sequence chunks.
model:
  init_args:
    conditioning: return      # the actions (Discrete(15)) are the store's
    rssm:
      latent: categorical
      groups: 16
    objective:
      action_weight: 1.0
    optim:
      warmup_steps: 200
data:
  init_args:
    augment: null
    context_length: 32        # and frame_stack: the model's too (arp fit links them)
