# ARP-DT+ labels: the same stores relabelled with the fine-tuned encoder (section 3.3).
#   arp label --config configs/tasks/maze_iii/label.yaml --config configs/tasks/maze_iii/label_plus.yaml
# The adapter checkpoint comes from `arp fit --config configs/tasks/maze_iii/finetune.yaml`.
name: arp_plus
encoder:
  name: adapter
  checkpoint: runs/maze_iii/finetune/checkpoints/best.ckpt
report_dir: runs/maze_iii/label_plus
