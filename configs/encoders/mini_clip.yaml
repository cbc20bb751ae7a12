# The project-pretrained mini-CLIP (64x64 ViT, open_clip architecture MiniCLIP-64).
# Build its checkpoint once: arp fit --config configs/pretrain/mini_clip.yaml
# Overlay on a label config: arp label --config configs/maze_i/label.yaml --config configs/encoders/mini_clip.yaml
encoder:
  name: mini_clip
  checkpoint: runs/pretrain/mini_clip/mini_clip.pt   # null: random weights (seed below)
  seed: 0
  device: cpu
  precision: float32
  batch_size: 256
