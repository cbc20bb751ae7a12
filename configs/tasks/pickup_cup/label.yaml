# Pick Up Cup: multimodal rewards and returns-to-go for the stores of configs/tasks/pickup_cup/data.yaml.
#   arp label --config configs/tasks/pickup_cup/label.yaml
# The RSSM encodes pixels itself, so no features are cached. Swap the encoder by overlaying
# --config configs/encoders/vit_b16_openai.yaml (the paper's CLIP).
stores:                     # the first store is the training split (min reward, return scale)
  - data/pickup_cup/train.h5
  - data/pickup_cup/val.h5
  - data/pickup_cup/test.h5
name: arp
encoder:
  name: mini_clip
reward:
  name: cosine
  scale: 100.0
instruction: null           # null: the store's instruction
returns:                    # R_t = sum_{i >= t} gamma^(i - t) (r_i - m) / scale
  gamma: 1.0
  subtract_min: true        # m: the training store's minimum reward
  return_scale: null        # null: a power of ten that brings training returns into [0, 1]
caches:                     # no encoder outputs cached
  features: null
batch_size: 256
report_dir: runs/pickup_cup/label   # reward curves (PNG + TensorBoard) and reward_quality.json
plot_episodes: 3
