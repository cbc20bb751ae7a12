# Fine-tuning ablation (paper Table "fine-tuning objectives"): L_IDM only.
#   arp fit --config configs/maze_i/finetune.yaml --config configs/maze_i/finetune_idm_only.yaml
trainer:
  default_root_dir: runs/maze_i/finetune_idm_only
  logger:
    init_args:
      name: finetune_idm_only
model:
  init_args:
    vip_weight: 0.0
