# The paper's reward: scale * cos(image, instruction); scale = CLIP's logit scale (100).
reward:
  name: cosine
  scale: 100.0
