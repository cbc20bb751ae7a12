# GC-DT (paper, appendix B): ARP-DT whose returns come from the goal_image reward (minus the
# distance of CLIP image embeddings to the episode's goal frame).
#   arp label --config configs/tasks/maze_i/label.yaml --name goal_image --reward '{name: goal_image}'
#   arp fit --config configs/tasks/maze_i/fit.yaml --config configs/methods/gc_dt.yaml
model:
  class_path: arp_lightning.models.arp_dt.ARPDecisionTransformer
  init_args:
    obs_encoder:               # the frozen mini-CLIP's 8 x 8 patch tokens through a conv pool
      name: frozen_patch_tokens
      encoder: {name: mini_clip}
      channels: 32
      out_dim: 128
    conditioning: return
    transformer:
      timestep_embedding: false  # with it the policy fits p(a_t | t) and ignores the frame
      width: 128
      layers: 2
      heads: 4
    return_loss:
      weight: 0.001  # lambda, appendix A: 0.001 Maze, 0.01 CoinRun (a task's return_weight)
      scale: 0.1     # as ARP-DT's: at 1 its returns (0.002-0.66) went unread, TV 0.000 on
                     # every paper_main task (bench/RESULTS.md, issue 37)
    optim:
      lr: 0.0005
      weight_decay: 0.00005
      warmup_steps: 200
data:
  init_args:
    label: goal_image
    features: mini_clip_patches   # arp label --caches.patch_tokens mini_clip_patches
    context_length: 4         # and frame_stack: the model's too (arp fit links them)
    frame_stack: 1
    batch_size: 64
