# Pick Up Cup expert demonstrations at paper scale (100 demos, section 4.2 and appendix D).
# arp collect --config configs/tasks/pickup_cup/data.yaml
# The paper's frames are 256x256; env_kwargs: {frame_size: 256} gives those.
env: arp/PickUpCup-train-v0
expert: pickup_cup_script
out_dir: data/pickup_cup
env_kwargs: {frame_size: 64}
splits:
  # training levels [0, 500): the red cup in the 80% of the table behind the cyan line
  train: {episodes: 100, seed: 0}
  # held-out levels of the training distribution (same variant, levels [500, 1000))
  val: {episodes: 20, seed: 1, start_level: 500, num_levels: 500}
  # the test env (goal images for the goal-conditioned baselines): the other 20% of the table
  test: {env: arp/PickUpCup-test-v0, episodes: 20, seed: 2}
