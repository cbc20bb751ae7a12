# Maze I: multimodal rewards and returns-to-go for the stores of configs/tasks/maze_i/data.yaml.
#   arp label --config configs/tasks/maze_i/label.yaml
# Swap parts by overlaying: --config configs/encoders/vit_b16_openai.yaml (the paper's CLIP),
# --config configs/rewards/goal_image.yaml (GC-DT), --config configs/rewards/random_text.yaml.
stores:                     # the first store is the training split (min reward, return scale)
  - data/maze_i/train.h5
  - data/maze_i/val.h5
  - data/maze_i/test.h5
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
caches:                     # encoder outputs the policies read instead of frames
  features: null            # a name here caches image embeddings as features/<name>
  patch_tokens: mini_clip_patches   # the policies' spatial view: features/<name> [N, 8, 8, C]
batch_size: 256
report_dir: runs/maze_i/label   # reward curves (PNG + TensorBoard) and reward_quality.json
plot_episodes: 3
