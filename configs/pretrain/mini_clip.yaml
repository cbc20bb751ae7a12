# Contrastive pretraining of the mini-CLIP (MiniCLIP-v2) on the synthetic captioned corpus v2
# (top-down mazes and side-view platformers, graded relations, scene groups of 4 agent
# positions as hard negatives; arp_lightning/corpus). CPU, 2 cores.
#   arp fit --config configs/pretrain/mini_clip.yaml
#   arp fit --config configs/pretrain/mini_clip.yaml --ckpt_path last     # resume after a stop
# Exports runs/pretrain/mini_clip/mini_clip_v2.safetensors and its record (.json: fingerprint,
# this config, final metrics); the shipped copy is plugins/encoders/weights/.
seed_everything: 0
trainer:
  accelerator: cpu
  devices: 1
  max_steps: 6500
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
      version: 0                        # a resumed run continues the same curves
  callbacks:
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint
      init_args:
        dirpath: runs/pretrain/mini_clip/checkpoints
        every_n_train_steps: 250
        save_last: true
        save_top_k: 0
model:
  class_path: arp_lightning.models.clip_pretrain.MiniClipPretrain
  init_args:
    encoder: {name: mini_clip, checkpoint: null}   # the architecture, random weights
    optim:
      lr: 0.001
      weight_decay: 0.1
      warmup_steps: 300
    seed: 0
    export_path: runs/pretrain/mini_clip/mini_clip_v2.safetensors
    probe_seed: 2                         # the progress probe: held-out groups of 8
    probe_groups: 64
data:
  class_path: arp_lightning.data.captioned_scenes.CaptionedScenesDataModule
  init_args:
    seed: 0
    train_size: 10000000
    val_size: 512
    batch_size: 128
    group_size: 4
    num_workers: 0
