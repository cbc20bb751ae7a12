# The project-pretrained mini-CLIP (64x64 ViT, open_clip architecture MiniCLIP-v2), shipped in
# plugins/encoders/weights/ (its record beside it: fingerprint, pretraining config, metrics).
# Retrain it: arp fit --config configs/pretrain/mini_clip.yaml [--config configs/pretrain/mini_clip_tabletop.yaml],
# then point checkpoint at the export.
# Overlay on a label config: arp label --config configs/tasks/maze_i/label.yaml --config configs/encoders/mini_clip.yaml
encoder:
  name: mini_clip                      # checkpoint left out: the shipped weights; null: random
  seed: 0
  device: cpu
  precision: float32
  batch_size: 256
