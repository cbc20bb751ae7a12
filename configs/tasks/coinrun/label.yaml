# CoinRun and CoinRun-bluegem: multimodal rewards and returns-to-go for the stores of
# configs/tasks/coinrun/data.yaml (the bluegem store gets its own instruction, "The goal is to
# collect the blue gem.", from its env).
#   arp label --config configs/tasks/coinrun/label.yaml
# Swap parts by overlaying: --config configs/encoders/vit_b16_openai.yaml (the paper's CLIP),
# --config configs/rewards/goal_image.yaml (GC-DT), --config configs/rewards/random_text.yaml.
stores:                     # the first store is the training split (min reward, return scale)
  - data/coinrun/train.h5
  - data/coinrun/val.h5
  - data/coinrun/test.h5
  - data/coinrun/test_bluegem.h5
name: arp
encoder:
  name: mini_clip           # the shipped mini-CLIP
reward:
  name: cosine
  scale: 100.0
instruction: null           # null: each store's instruction
returns:                    # R_t = sum_{i >= t} gamma^(i - t) (r_i - m) / scale
  gamma: 1.0
  subtract_min: true        # m: the training store's minimum reward
  return_scale: null        # null: a power of ten that brings training returns into [0, 1]
caches:                     # encoder outputs the policies read instead of frames
  features: null            # a name here caches image embeddings as features/<name>
  patch_tokens: mini_clip_patches   # the policies' spatial view: features/<name> [N, 8, 8, C]
  # and, for the training store, the tokens of 4 copies of every frame under the policies'
  # colour jitter and rotation (appendix A; equal to their data.augment),
  # features/<name>_augmented
  augment_patch_tokens: {brightness: 0.3, contrast: 0.3, saturation: 0.3, hue: 0.05, degrees: 5.0}
  augment_copies: 4
batch_size: 256
report_dir: runs/coinrun/label  # reward curves (PNG + TensorBoard) and reward_quality.json
plot_episodes: 3
