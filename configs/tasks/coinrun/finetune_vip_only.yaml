# Fine-tuning ablation on CoinRun (paper section 4.6, Table "fine-tuning objectives"): L_VIP only.
#   arp fit --config configs/tasks/coinrun/finetune.yaml --config configs/tasks/coinrun/finetune_vip_only.yaml
trainer:
  default_root_dir: runs/coinrun/finetune_vip_only
  logger:
    init_args:
      name: finetune_vip_only
  callbacks:                          # its own best.ckpt, beside the full objective's
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint
      init_args:
        dirpath: runs/coinrun/finetune_vip_only/checkpoints
        monitor: val/loss
        mode: min
        save_top_k: 1
        filename: best
        enable_version_counter: false
        save_last: true
model:
  init_args:
    beta: 0.0
