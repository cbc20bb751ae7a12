# Fine-tuning ablation on CoinRun (paper section 4.6, Table "fine-tuning objectives"): L_IDM only.
#   arp fit --config configs/tasks/coinrun/finetune.yaml --config configs/tasks/coinrun/finetune_idm_only.yaml
trainer:
  default_root_dir: runs/coinrun/finetune_idm_only
  logger:
    init_args:
      name: finetune_idm_only
  callbacks:                          # its own best.ckpt, beside the full objective's
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint
      init_args:
        dirpath: runs/coinrun/finetune_idm_only/checkpoints
        monitor: val/loss
        mode: min
        save_top_k: 1
        filename: best
        enable_version_counter: false
        save_last: true
model:
  init_args:
    vip_weight: 0.0
