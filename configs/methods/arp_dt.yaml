# ARP-DT (paper, appendix A): tokens (o_t, R_t, a_t), 2 layers, 4 heads, context 4,
# CE(action) + lambda * MSE(return), AdamW lr 5e-4 wd 5e-5, warmup + cosine, batch 64. On a task:
#   arp collect --config configs/tasks/maze_i/data.yaml
#   arp label --config configs/tasks/maze_i/label.yaml     (caches the patch tokens too)
#   arp fit --config configs/tasks/maze_i/fit.yaml --config configs/methods/arp_dt.yaml
# The policy sees the frozen mini-CLIP's patch tokens (the label's cache, the same encoder pass
# that gives the reward online) through a trainable conv pool. Other pathways:
# obs_encoder {name: frozen_features, encoder: {name: mini_clip}} with data.init_args.features:
# mini_clip reads the pooled embedding only (it cannot see where the walls are); {name:
# impala_cnn} with data.init_args.features: null trains a CNN on pixels.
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
      scale: 0.1     # R_t / 0.1 in and out of the model: the labels' returns (0.01-0.2) then
                     # reach the frame tokens' range and are read (bench/RESULTS.md, issue 35)
    optim:
      lr: 0.0005
      weight_decay: 0.00005
      warmup_steps: 200
data:
  init_args:
    label: arp
    features: mini_clip_patches   # arp label --caches.patch_tokens mini_clip_patches
    context_length: 4         # and frame_stack: the model's too (arp fit links them)
    frame_stack: 1
    batch_size: 64
