# Fine-tuning ablation (paper Table "fine-tuning objectives"): L_IDM only.
#   arp fit --config configs/tasks/maze_i/finetune.yaml --config configs/tasks/maze_i/finetune_idm_only.yaml
trainer:
  default_root_dir: runs/maze_i/finetune_idm_only
  logger:
    init_args:
      name: finetune_idm_only
  callbacks:                          # its own best.ckpt and last.ckpt, beside the full objective's
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint
      init_args:
        dirpath: runs/maze_i/finetune_idm_only/checkpoints
        monitor: val/loss
        mode: min
        save_top_k: 1
        filename: best
        enable_version_counter: false
        save_last: true
model:
  init_args:
    vip_weight: 0.0
