# ARP-RSSM+ labels: the same stores relabelled with the fine-tuned encoder (section 3.3).
#   arp label --config configs/tasks/pickup_cup/label.yaml --config configs/tasks/pickup_cup/label_plus.yaml
# The adapter checkpoint comes from `arp fit --config configs/tasks/pickup_cup/finetune.yaml`.
name: arp_plus
encoder:
  name: adapter
  checkpoint: runs/pickup_cup/finetune/checkpoints/best.ckpt
report_dir: runs/pickup_cup/label_plus
