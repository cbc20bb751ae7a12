# Rollouts on the dev split (configs/tasks/pickup_cup/data_dev.yaml's variants) for the test region's
# design choices: `near` plays dev-near's own levels, where the demonstrations' cups stood (as
# the experiments' training region plays the training levels); `far` the 20% of the training
# region beyond them that no demonstration shows. Never the test region.
#   arp evaluate --config configs/tasks/pickup_cup/evaluate_dev.yaml --ckpt <run>/checkpoints/final.ckpt
envs: {near: arp/PickUpCup-dev-near-v0, far: arp/PickUpCup-dev-far-v0}
episodes: 50
quantile: 0.5               # as configs/tasks/pickup_cup/evaluate.yaml
videos: 2
rollout:
  expert: pickup_cup_script
  batch_size: 50
