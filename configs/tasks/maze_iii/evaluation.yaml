# Rollout evaluation for Maze III (section 4.3: Maze II's training levels, Maze III's test
# env): expert-normalized score on train and test levels.
class_path: arp_lightning.callbacks.rollout.RolloutEvaluation
init_args:
  envs: {train: arp/MazeII-train-v0, test: arp/MazeIII-test-v0}
  episodes: 100
  every_n_epochs: 10
  quantile: 0.9
  expert: maze_bfs
  batch_size: 100
  videos: 2
