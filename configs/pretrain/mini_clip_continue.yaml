# Continued pretraining: overlay on configs/pretrain/mini_clip.yaml that starts from exported
# weights (model.init_weights) with a fresh warmup + cosine schedule of its own length.
#   arp fit --config configs/pretrain/mini_clip.yaml --config configs/pretrain/mini_clip_continue.yaml
# The shipped weights were made this way: 2,250 steps of the from-scratch config at commit
# 8625472 (whose captions named objects in view by their full names only), exported, then
# this overlay on the current corpus (plugins/encoders/weights/mini_clip_v2.json records it).
trainer:
  max_steps: 5000
  default_root_dir: runs/pretrain/mini_clip_continue
  logger:
    class_path: lightning.pytorch.loggers.TensorBoardLogger
    init_args:
      save_dir: runs/pretrain/mini_clip_continue
      name: tensorboard
      version: 0
  callbacks:
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint
      init_args:
        dirpath: runs/pretrain/mini_clip_continue/checkpoints
        every_n_train_steps: 250
        save_last: true
        save_top_k: 0
model:
  init_args:
    optim:
      warmup_steps: 100
    init_weights: runs/pretrain/mini_clip_stage1/mini_clip_v2_stage1.safetensors
    export_path: runs/pretrain/mini_clip_continue/mini_clip_v2.safetensors
