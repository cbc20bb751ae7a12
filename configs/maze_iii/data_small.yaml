# Maze III at a small CPU scale: Maze II training demos, Maze III test env.
# arp collect --config configs/maze_iii/data_small.yaml
env: arp/MazeII-train-v0
expert: maze_bfs
out_dir: data/maze_iii_small
env_kwargs: {frame_size: 64}
splits:
  # training levels [0, 500), as in the paper
  train: {episodes: 40, seed: 0}
  # held-out levels of the training distribution (same variant, levels [500, 1000))
  val: {episodes: 10, seed: 1, start_level: 500, num_levels: 500}
  # the test env (goal images for the goal-conditioned baselines)
  test: {env: arp/MazeIII-test-v0, episodes: 10, seed: 2}
