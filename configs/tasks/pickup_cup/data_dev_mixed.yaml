# Mixed demonstrations on the dev split (issue 23: a way for the return into the moves). As
# configs/tasks/pickup_cup/data_dev.yaml's recovery demos on dev-near, but a quarter of the levels
# (drawn from each level's seed) are played for the distractor instead and kept although
# they fail. Their first frame does not say which cup the episode lifts; only the episode's
# return can, so a return-conditioned world model has a reason to read R_t, which the clean
# demos, whose every move follows from the frame, never give it (bench/RESULTS.md, "Mixed
# demonstrations: can the return steer?"). A pilot of what ARP's reward can do, not the
# paper's setting (whose demonstrations are all expert ones); the test region is never read.
#   arp collect --config configs/tasks/pickup_cup/data_dev_mixed.yaml
env: arp/PickUpCup-dev-near-v0
expert: {name: pickup_cup_script, perturbed_fraction: 0.5, distractor_fraction: 0.25}
keep_failures: true
out_dir: data/pickup_cup_dev_mixed
env_kwargs: {frame_size: 64, max_episode_steps: 50}
splits:
  train: {episodes: 1000, seed: 0}
  val: {episodes: 20, seed: 1, start_level: 500, num_levels: 500}
