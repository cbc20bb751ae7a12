# Rollout evaluation for Maze I (section 4.1): expert-normalized score on train and test levels.
class_path: arp_lightning.callbacks.rollout.RolloutEvaluation
init_args:
  envs: {train: arp/MazeI-train-v0, test: arp/MazeI-test-v0}
  episodes: 100
  every_n_epochs: 10
  quantile: 0.9
  expert: maze_bfs
  batch_size: 100
  videos: 2
