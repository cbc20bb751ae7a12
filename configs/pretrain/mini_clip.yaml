# Contrastive pretraining of the mini-CLIP on the synthetic captioned corpus (CPU, 2 cores).
#   arp fit --config configs/pretrain/mini_clip.yaml
# Exports runs/pretrain/mini_clip/mini_clip.pt, the default checkpoint of the mini_clip encoder.
seed_everything: 0
trainer:
  accelerator: cpu
  devices: 1
  max_steps: 1500
  val_check_interval: 500
  check_val_every_n_epoch: null
  num_sanity_val_steps: 0
  log_every_n_steps: 20
  gradient_clip_val: 1.0
  default_root_dir: runs/pretrain/mini_clip
  logger:
    class_path: lightning.pytorch.loggers.TensorBoardLogger
    init_args:
      save_dir: runs/pretrain/mini_clip
      name: tensorboard
  enable_checkpointing: false
model:
  class_path: arp_lightning.models.clip_pretrain.MiniClipPretrain
  init_args:
    architecture: MiniCLIP-64
    lr: 0.001
    weight_decay: 0.1
    warmup_steps: 50
    seed: 0
    export_path: runs/pretrain/mini_clip/mini_clip.pt
data:
  class_path: arp_lightning.models.clip_pretrain.CaptionedScenesDataModule
  init_args:
    seed: 0
    train_size: 1000000
    val_size: 512
    batch_size: 64
    num_workers: 0
