# The paper's encoder: open_clip ViT-B-16 with the OpenAI weights (section 4.1).
# Weights are never downloaded by arp: they must already be in open_clip's cache, or give a
# local file as `pretrained`. `pretrained: null` gives random weights (speed runs only).
encoder:
  name: open_clip
  model: ViT-B-16
  pretrained: openai
  device: cpu
  precision: float32
  batch_size: 64
