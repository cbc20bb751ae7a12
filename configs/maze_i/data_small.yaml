# Maze I expert demonstrations at a small CPU scale (tests, smoke runs).
# arp collect --config configs/maze_i/data_small.yaml
env: arp/MazeI-train-v0
expert: maze_bfs
out_dir: data/maze_i_small
env_kwargs: {frame_size: 64}
splits:
  # training levels [0, 500), as in the paper
  train: {episodes: 40, seed: 0}
  # held-out levels of the training distribution (same variant, levels [500, 1000))
  val: {episodes: 10, seed: 1, start_level: 500, num_levels: 500}
  # the test env (goal images for the goal-conditioned baselines)
  test: {env: arp/MazeI-test-v0, episodes: 10, seed: 2}
