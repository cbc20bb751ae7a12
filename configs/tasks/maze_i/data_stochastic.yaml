# Maze I demonstrations of a stochastic expert (paper section 4.1: the paper's demos are PPG
# agents' sampled rollouts, not a planner's): the BFS expert's move with probability 0.8, a
# uniformly random action otherwise, the expert planning on from where it lands. Otherwise
# as configs/tasks/maze_i/data.yaml (1000 train demos on levels [0, 500)).
#   arp collect --config configs/tasks/maze_i/data_stochastic.yaml
#   arp label --config configs/tasks/maze_i/label.yaml --stores '[data/maze_i_stochastic/train.h5,
#     data/maze_i_stochastic/val.h5, data/maze_i_stochastic/test.h5]'
# bench/RESULTS.md, "A stochastic expert": whether the policies then read their return.
env: arp/MazeI-train-v0
expert: {name: epsilon_greedy, expert: maze_bfs, epsilon: 0.2}
out_dir: data/maze_i_stochastic
env_kwargs: {frame_size: 64}
splits:
  train: {episodes: 1000, seed: 0}
  val: {episodes: 100, seed: 1, start_level: 500, num_levels: 500}
  test: {env: arp/MazeI-test-v0, episodes: 100, seed: 2}
