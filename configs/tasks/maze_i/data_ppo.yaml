# Maze I demonstrations of an RL expert, as the paper's are (section 4.1: sampled rollouts of
# RL agents, kept only when they succeed within a length cap): the PPO agent of
# configs/tasks/maze_i/ppo.yaml, its actions sampled from the policy with a per-level seed
# (plugins/experts/ppo.py), episodes that fail or run past max_length steps drawn again.
#   arp train-expert --config configs/tasks/maze_i/ppo.yaml     # first (resumable)
#   arp collect --config configs/tasks/maze_i/data_ppo.yaml
#   arp label --config configs/tasks/maze_i/label.yaml --stores '[data/maze_i_ppo/train.h5,
#     data/maze_i_ppo/val.h5]'
# No test split: trained on the training levels, the agent seeks the top-right corner on the
# test levels (the goal misgeneralization the paper studies) and rarely succeeds there, so the
# goal images of the goal-conditioned baselines come from data.yaml's test store. A split
# stops with an error where the agent succeeds within the cap on under a third of its
# episodes (collect draws at most three episodes per one asked).
env: arp/MazeI-train-v0
expert: {name: ppo, checkpoint: runs/experts/ppo/maze_i/last.zip, deterministic: false}
out_dir: data/maze_i_ppo
env_kwargs: {frame_size: 64}      # as the agent was trained
keep_failures: false              # the success filter
# the length cap: the planner's paths are 8-48 steps (18.8 on average) on the 500 training
# levels, so 150 leaves room for sampled detours and drops episodes that wander (the env
# stops at 500)
max_length: 150
splits:
  # training levels [0, 500), as in the paper
  train: {episodes: 1000, seed: 0}
  # held-out levels of the training distribution (same variant, levels [500, 1000))
  val: {episodes: 100, seed: 1, start_level: 500, num_levels: 500}
