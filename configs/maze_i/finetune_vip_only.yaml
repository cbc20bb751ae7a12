# Fine-tuning ablation (paper Table "fine-tuning objectives"): L_VIP only.
#   arp fit --config configs/maze_i/finetune.yaml --config configs/maze_i/finetune_vip_only.yaml
trainer:
  default_root_dir: runs/maze_i/finetune_vip_only
  logger:
    init_args:
      name: finetune_vip_only
model:
  init_args:
    beta: 0.0
