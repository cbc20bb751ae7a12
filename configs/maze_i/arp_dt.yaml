# ARP-DT on Maze I (paper, appendix A): tokens (o_t, R_t, a_t), 2 layers, 4 heads, context 4,
# CE(action) + 0.001 * MSE(return), AdamW lr 5e-4 wd 5e-5, warmup + cosine, batch 64.
#   arp collect --config configs/maze_i/data.yaml
#   arp label --config configs/maze_i/label.yaml --features mini_clip
#   arp fit --config configs/maze_i/arp_dt.yaml
# The policy sees frozen mini-CLIP features (the label's cache) through a trainable adapter;
# model.init_args.obs_encoder: {name: impala_cnn} with data.init_args.features: null trains a
# CNN on pixels instead.
seed_everything: 0
trainer: trainer.yaml
model:
  class_path: arp_lightning.models.arp_dt.ARPDecisionTransformer
  init_args:
    obs_encoder:
      name: frozen_features
      encoder: {name: mini_clip}
      hidden_dim: 256
      out_dim: 128
    conditioning: return
    context_length: 4
    frame_stack: 1
    width: 128
    layers: 2
    heads: 4
    return_weight: 0.001
    lr: 0.0005
    weight_decay: 0.00005
    warmup_steps: 200
data:
  class_path: arp_lightning.data.datamodule.TrajectoryDataModule
  init_args:
    train: data/maze_i/train.h5
    val: data/maze_i/val.h5
    label: arp
    features: mini_clip
    context_length: 4
    frame_stack: 1
    batch_size: 64
    num_workers: 2
