# Continued pretraining with the tabletop domain (issue 15): overlay on
# configs/pretrain/mini_clip.yaml that starts from the MiniCLIP-v2 weights and trains on the
# corpus of three domains (top-down 0.4, side-view 0.3, pybullet tabletop 0.3;
# arp_lightning/corpus), so that one mini-CLIP knows every task's world, as CLIP is one
# model. An auxiliary loss makes the patch tokens say where the agent is (v2's image
# embedding could not tell the members of a maze scene group apart). A DataLoader worker
# renders the scenes beside the training thread.
#   git show eca4b4d:plugins/encoders/weights/mini_clip_v2.safetensors > runs/pretrain/mini_clip_v2.safetensors
#   arp fit --config configs/pretrain/mini_clip.yaml --config configs/pretrain/mini_clip_tabletop.yaml
#   ... --ckpt_path last                                    # resume after a stop
# Exports runs/pretrain/mini_clip_v3/mini_clip_v3.safetensors and its record; the shipped
# copy is plugins/encoders/weights/ (made by this file, 3,000 steps, about 70 min of one
# core beside other jobs; bench/RESULTS.md "The tabletop corpus and MiniCLIP v3").
trainer:
  max_steps: 3000
  default_root_dir: runs/pretrain/mini_clip_v3
  logger:
    class_path: lightning.pytorch.loggers.TensorBoardLogger
    init_args:
      save_dir: runs/pretrain/mini_clip_v3
      name: tensorboard
      version: 0
  callbacks:
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint
      init_args:
        dirpath: runs/pretrain/mini_clip_v3/checkpoints
        every_n_train_steps: 250
        save_last: true
        save_top_k: 0
model:
  init_args:
    optim:
      lr: 0.0005
      warmup_steps: 100
    init_weights: runs/pretrain/mini_clip_v2.safetensors   # the v2 weights (git show above)
    locate_weight: 1.0        # + the agent-locating loss on the patch tokens (losses.py)
    export_path: runs/pretrain/mini_clip_v3/mini_clip_v3.safetensors
data:
  init_args:
    num_workers: 1
