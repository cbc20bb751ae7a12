# Pick Up Cup expert demonstrations for the CPU-scale ARP-RSSM runs (issue 15): 1000 episodes
# on the 500 training levels (a level is drawn per episode, so about 430 distinct layouts),
# instead of the paper's 100 demos; val and test as in configs/tasks/pickup_cup/data.yaml.
#   arp collect --config configs/tasks/pickup_cup/data_cpu.yaml
#   arp label --config configs/tasks/pickup_cup/label.yaml --stores '[data/pickup_cup_cpu/train.h5, data/pickup_cup_cpu/val.h5, data/pickup_cup_cpu/test.h5]'
env: arp/PickUpCup-train-v0
expert: pickup_cup_script
out_dir: data/pickup_cup_cpu
env_kwargs: {frame_size: 64}
splits:
  # training levels [0, 500): the red cup in the 80% of the table behind the cyan line
  train: {episodes: 1000, seed: 0}
  # held-out levels of the training distribution (same variant, levels [500, 1000))
  val: {episodes: 20, seed: 1, start_level: 500, num_levels: 500}
  # the test env (goal images for the goal-conditioned baselines): the other 20% of the table
  test: {env: arp/PickUpCup-test-v0, episodes: 20, seed: 2}
