# `arp evaluate` settings for Pick Up Cup (section 4.2; the paper scores 100 rollouts per env):
#   arp evaluate --config configs/tasks/pickup_cup/evaluate.yaml --ckpt runs/pickup_cup/<run>/checkpoints/last.ckpt
envs: {train: arp/PickUpCup-train-v0, test: arp/PickUpCup-test-v0}
episodes: 100
quantile: 0.5               # target return: the 50% quantile of the training returns (RLBench)
videos: 2
rollout:
  expert: pickup_cup_script # normalizes the score: its success on the same levels
  batch_size: 50
