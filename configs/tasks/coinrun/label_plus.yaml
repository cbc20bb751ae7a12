# ARP-DT+ labels: the CoinRun stores relabelled with the fine-tuned encoder (section 3.3).
#   arp label --config configs/tasks/coinrun/label.yaml --config configs/tasks/coinrun/label_plus.yaml
# The adapter checkpoint comes from `arp fit --config configs/tasks/coinrun/finetune.yaml`.
name: arp_plus
encoder:
  name: adapter
  checkpoint: runs/coinrun/finetune/checkpoints/best.ckpt
report_dir: runs/coinrun/label_plus
