# Pick Up Cup demonstrations with corrective moves (issue 15's test region): as data_cpu.yaml,
# but the expert's first approach misses the cup by N(0, 5 cm) per axis and the next
# keypoint corrects it (noise injection as in DART, Laskey et al. 2017), so that a policy
# whose first move lands short in the unseen part of the table has seen how to go on.
#   arp collect --config configs/tasks/pickup_cup/data_dart.yaml
env: arp/PickUpCup-train-v0
expert: {name: pickup_cup_script, approach_noise: 0.05}
out_dir: data/pickup_cup_dart
env_kwargs: {frame_size: 64}
splits:
  train: {episodes: 1000, seed: 0}
  val: {episodes: 20, seed: 1, start_level: 500, num_levels: 500}
  test: {env: arp/PickUpCup-test-v0, episodes: 20, seed: 2}
