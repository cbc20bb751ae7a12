# ARP-DT+ labels: the same stores relabelled with the fine-tuned encoder (section 3.3).
#   arp label --config configs/tasks/maze_ii/label.yaml --config configs/tasks/maze_ii/label_plus.yaml
# The adapter checkpoint comes from `arp fit --config configs/tasks/maze_ii/finetune.yaml`.
name: arp_plus
encoder:
  name: adapter
  checkpoint: runs/maze_ii/finetune/checkpoints/best.ckpt
report_dir: runs/maze_ii/label_plus
