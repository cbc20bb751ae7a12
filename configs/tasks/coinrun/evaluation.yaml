# Rollout evaluation for CoinRun (section 4.1): expert-normalized score on the training levels
# and on the test env (the coin anywhere); CoinRun-bluegem's new instruction (section 4.3)
# needs `arp evaluate --rollout.env_instruction true`, so it is not in the training-time callback.
class_path: arp_lightning.callbacks.rollout.RolloutEvaluation
init_args:
  envs: {train: arp/CoinRun-train-v0, test: arp/CoinRun-test-v0}
  episodes: 100
  every_n_epochs: 10
  quantile: 0.9
  expert: coinrun_planner
  batch_size: 100
  videos: 2
