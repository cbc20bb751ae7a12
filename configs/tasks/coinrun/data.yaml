# CoinRun expert demonstrations at paper scale (500 demos, section 4.1 and appendix A).
# arp collect --config configs/tasks/coinrun/data.yaml
env: arp/CoinRun-train-v0
expert: coinrun_planner
out_dir: data/coinrun
env_kwargs: {frame_size: 64}
splits:
  # training levels [0, 500), as in the paper
  train: {episodes: 500, seed: 0}
  # held-out levels of the training distribution (same variant, levels [500, 1000))
  val: {episodes: 50, seed: 1, start_level: 500, num_levels: 500}
  # the test envs (goal images for the goal-conditioned baselines): CoinRun, CoinRun-bluegem
  test: {env: arp/CoinRun-test-v0, episodes: 100, seed: 2}
  test_bluegem: {env: arp/CoinRunBluegem-test-v0, episodes: 100, seed: 3}
