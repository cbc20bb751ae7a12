# Reward maps on MazeI levels: the agent on every free cell, each frame's reward, heat maps
# (PNG + TensorBoard) and per-level Spearman of reward against minus the BFS distance to the
# goal (plus goal-vs-distractor AUC where the level has distractors).
#   arp reward-map --config configs/tasks/maze_i/reward_map.yaml
# Any encoder, reward or instruction: --config configs/encoders/vit_b16_openai.yaml,
# --encoder '{name: adapter, checkpoint: runs/maze_i/finetune/checkpoints/best.ckpt}' (ARP-DT+).
envs:
  - arp/MazeI-train-v0
  - arp/MazeI-test-v0
levels: 100
encoder:
  name: mini_clip           # the shipped mini-CLIP
reward:
  name: cosine
  scale: 100.0
instruction: null           # null: each env's instruction
expert: maze_bfs            # goal frames for image rewards (GC-DT)
out_dir: runs/maze_i/reward_map
plot_levels: 6
