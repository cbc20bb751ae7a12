# InstructRL-style baseline on Maze I (paper, section 4.1): the same backbone and data as
# ARP-DT, conditioned on a static text embedding of the instruction instead of returns.
#   arp fit --config configs/maze_i/instructrl.yaml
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
    conditioning: text
    instruction: Navigate a maze to collect the yellow cheese.
    text_encoder: {name: mini_clip}
    context_length: 4
    frame_stack: 1
    width: 128
    layers: 2
    heads: 4
    return_weight: 0.0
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
