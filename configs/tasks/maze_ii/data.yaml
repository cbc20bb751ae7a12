# Maze II expert demonstrations at paper scale (1000 demos, section 4.1).
# arp collect --config configs/tasks/maze_ii/data.yaml
env: arp/MazeII-train-v0
expert: maze_bfs
out_dir: data/maze_ii
env_kwargs: {frame_size: 64}
splits:
  # training levels [0, 500), as in the paper
  train: {episodes: 1000, seed: 0}
  # held-out levels of the training distribution (same variant, levels [500, 1000))
  val: {episodes: 100, seed: 1, start_level: 500, num_levels: 500}
  # the test env (goal images for the goal-conditioned baselines)
  test: {env: arp/MazeII-test-v0, episodes: 100, seed: 2}
