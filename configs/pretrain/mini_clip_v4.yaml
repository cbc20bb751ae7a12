# MiniCLIP v4, grounded patches (issue 21): overlay on configs/pretrain/mini_clip.yaml that
# continues the MiniCLIP-v3 weights on the corpus of three domains with, beside the
# contrastive loss, the agent-locating loss and the dense grounding loss: every patch's
# joint-space embedding (the last-block token through ln_post and the projection) against
# the texts of every region name of the corpus ("a yellow cheese", "a mouse", "a wall", ...;
# arp_lightning/corpus REGION_TEXTS), labelled from what the scene's pixels show, with
# patches of walls, floor, ground and sky weighted 0.2. The locating head is exported with the
# weights: the mini_clip encoder's agent-centred embedding reads it (arp_lightning/grounding.py).
#   git show 63ab1e1:plugins/encoders/weights/mini_clip_v3.safetensors > runs/pretrain/mini_clip_v3.safetensors
#   OMP_NUM_THREADS=1 arp fit --config configs/pretrain/mini_clip.yaml --config configs/pretrain/mini_clip_v4.yaml
#   ... --ckpt_path last                                    # resume after a stop
# Exports runs/pretrain/mini_clip_v4/mini_clip_v4.safetensors and its record; the shipped
# copy is plugins/encoders/weights/ (made by this file: 2,000 steps, 42 min on the 2-core dev
# box beside other jobs; one torch thread, since two threads on a loaded 2-core machine were
# 3x slower; bench/RESULTS.md "MiniCLIP v4").
trainer:
  max_steps: 2000
  val_check_interval: 400
  default_root_dir: runs/pretrain/mini_clip_v4
  logger:
    class_path: lightning.pytorch.loggers.TensorBoardLogger
    init_args:
      save_dir: runs/pretrain/mini_clip_v4
      name: tensorboard
      version: 0
  callbacks:
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint
      init_args:
        dirpath: runs/pretrain/mini_clip_v4/checkpoints
        every_n_train_steps: 100
        save_last: true
        save_top_k: 0
model:
  init_args:
    optim:
      lr: 0.0001
      warmup_steps: 100
    init_weights: runs/pretrain/mini_clip_v3.safetensors   # the v3 weights (git show above)
    locate_weight: 1.0        # the agent-locating loss on the patch tokens
    ground_weight: 1.0        # the dense grounding loss on the patch embeddings
    stuff_weight: 0.2         # patches of walls, floor, ground, sky, table
    centred_width: 2.0        # the agent-centred probe's width in patches
    export_path: runs/pretrain/mini_clip_v4/mini_clip_v4.safetensors
data:
  init_args:
    batch_size: 64            # 16 groups of 4: about 1.3 s a step on one core of the dev box
    val_size: 256
    num_workers: 1
