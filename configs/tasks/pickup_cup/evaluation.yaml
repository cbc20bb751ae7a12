# Rollout evaluation for Pick Up Cup (section 4.2): success on the training region (the cup in
# 80% of the table) and the test region (the other 20%), normalized by the scripted expert's.
# Target return: the 50% quantile of the training returns (appendix D, RLBench).
class_path: arp_lightning.callbacks.rollout.RolloutEvaluation
init_args:
  envs: {train: arp/PickUpCup-train-v0, test: arp/PickUpCup-test-v0}
  episodes: 50
  every_n_epochs: 25
  quantile: 0.5
  expert: pickup_cup_script
  batch_size: 50
  videos: 2
