# Maze I demonstrations of a Boltzmann expert (paper section 4.1: the paper's demos are PPG
# agents' sampled rollouts, not a planner's): each move sampled with p ∝ exp(-d / 0.7) over
# the BFS distance d to the goal after it, and a move away from the goal starts a detour
# that goes on away with probability 0.9 a step before the planner walks back
# (plugins/experts/boltzmann.py; 42.9 steps an episode on levels 0-199 against the planner's
# 19.8). Otherwise as configs/tasks/maze_i/data.yaml (1000 train demos on levels [0, 500)).
#   arp collect --config configs/tasks/maze_i/data_boltzmann.yaml
#   arp label --config configs/tasks/maze_i/label.yaml --stores '[data/maze_i_boltzmann/train.h5,
#     data/maze_i_boltzmann/val.h5, data/maze_i_boltzmann/test.h5]'
env: arp/MazeI-train-v0
expert: {name: boltzmann, temperature: 0.7, persistence: 0.9}
out_dir: data/maze_i_boltzmann
env_kwargs: {frame_size: 64}
splits:
  train: {episodes: 1000, seed: 0}
  val: {episodes: 100, seed: 1, start_level: 500, num_levels: 500}
  test: {env: arp/MazeI-test-v0, episodes: 100, seed: 2}
