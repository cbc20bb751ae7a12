# ARP-DT+ encoder fine-tuning for Maze III on the Maze II training demonstrations
# (paper section 3.3, appendix D):
#   arp fit --config configs/tasks/maze_iii/finetune.yaml
# L_FT = L_VIP + beta * L_IDM on the frozen mini-CLIP with CLIP-Adapters on both towers.
# The checkpoint with the lowest val/loss is kept; label with it through
#   arp label --config configs/tasks/maze_iii/label.yaml --config configs/tasks/maze_iii/label_plus.yaml
seed_everything: 0
trainer:
  accelerator: cpu
  max_epochs: 20                      # paper: 20 epochs
  default_root_dir: runs/maze_iii/finetune
  logger:
    class_path: lightning.pytorch.loggers.TensorBoardLogger
    init_args:
      save_dir: runs/maze_iii
      name: finetune
  callbacks:
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint
      init_args:
        dirpath: runs/maze_iii/finetune/checkpoints
        monitor: val/loss
        mode: min
        save_top_k: 1
        filename: best
        enable_version_counter: false   # a rerun replaces best.ckpt
        save_last: true                 # last.ckpt: `--ckpt_path last` resumes a stopped fit
model:
  class_path: arp_lightning.models.adapter_finetuner.AdapterFinetuner
  init_args:
    encoder:                          # the frozen base encoder, as in configs/tasks/maze_iii/label.yaml
      name: mini_clip
    instruction: Navigate a maze to collect the line.
    adapter:
      hidden: 1024                    # paper: 2 layers, 1024 units
      ratio: 0.2
    idm_hidden: 512
    value_scale: 100.0                # v = 100 * cos, the reward's scale
    gamma: 0.98                       # VIP discount
    beta: 2.0                         # IDM weight: 2.0 Maze, 1.5 CoinRun
    vip_weight: 1.0
    lr: 1.0e-4                        # AdamW lr 1e-4, wd 1e-3
    weight_decay: 1.0e-3
data:
  class_path: arp_lightning.data.finetune_data.FinetuneDataModule
  init_args:
    train_store: data/maze_iii/train.h5
    val_store: data/maze_iii/val.h5
    batch_size: 64                    # paper: 64
    cache_features: true              # no augmentation on Maze, so features are computed once
    augment: null
    num_workers: 0
