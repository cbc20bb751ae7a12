# InstructRL-style baseline on CoinRun (paper, section 4.1): the same backbone, data and
# augmentation as ARP-DT, conditioned on a static text embedding of the instruction.
#   arp fit --config configs/coinrun/instructrl.yaml
seed_everything: 0
trainer: trainer.yaml
model:
  class_path: arp_lightning.models.arp_dt.ARPDecisionTransformer
  init_args:
    obs_encoder:               # the frozen mini-CLIP's 8 x 8 patch tokens through a conv pool
      name: frozen_patch_tokens
      encoder: {name: mini_clip}
      channels: 32
      out_dim: 128
    conditioning: text
    instruction: The goal is to collect the coin.
    text_encoder: {name: mini_clip}
    transformer:
      timestep_embedding: false  # with it the policy fits p(a_t | t) and ignores the frame
      width: 128
      layers: 2
      heads: 4
    return_loss:
      weight: 0.0  # no return head
    optim:
      lr: 0.0005
      weight_decay: 0.00005
      warmup_steps: 200
data:
  class_path: arp_lightning.data.datamodule.TrajectoryDataModule
  init_args:
    train: data/coinrun/train.h5
    val: data/coinrun/val.h5
    label: arp
    # the paper's CoinRun augmentation (appendix A): colour jitter and a small rotation, one
    # draw per window, of the frames the frozen encoder reads; read here from the 4 augmented
    # copies of the tokens `arp label` caches (configs/coinrun/label.yaml), so no encoder pass
    # per step (--config configs/coinrun/online_augment.yaml draws afresh at every step)
    features: mini_clip_patches
    augment: {brightness: 0.3, contrast: 0.3, saturation: 0.3, hue: 0.05, degrees: 5.0}
    context_length: 4         # and frame_stack: the model's too (arp fit links them)
    frame_stack: 1
    batch_size: 64
    num_workers: 2
