# The dev split for the test region's design choices (issue 23): recovery demonstrations as
# data_recovery.yaml's, but with the red cup in the robot's 60% of the table only
# (arp/PickUpCup-dev-near-v0), and demonstrations with the cup in the 20% beyond
# (arp/PickUpCup-dev-far-v0, inside the training distribution's 80%) to measure by how much a
# model's first move extrapolates there (bench/bench_first_move.py --store .../far.h5). The
# test region's levels are never read. No wrist camera: the conv encoder reads the front
# view only (add wrist_camera: true for the multi-view autoencoder).
#   arp collect --config configs/tasks/pickup_cup/data_dev.yaml
env: arp/PickUpCup-dev-near-v0
expert: {name: pickup_cup_script, perturbed_fraction: 0.5}
out_dir: data/pickup_cup_dev
env_kwargs: {frame_size: 64, max_episode_steps: 50}
splits:
  train: {episodes: 1000, seed: 0}
  val: {episodes: 20, seed: 1, start_level: 500, num_levels: 500}
  far: {env: arp/PickUpCup-dev-far-v0, episodes: 100, seed: 2}
