# Pick Up Cup: rewards along the scripted expert's keypoint episodes (above the cup,
# descend, close, lift) on fresh levels of both regions: the per-episode Spearman of reward
# against minus the steps left, the lift (the cup lifted against held), and target against
# distractor (the same script picking up the other cup: AUC of the last frames).
#   arp reward-map --config configs/tasks/pickup_cup/reward_map.yaml
envs:
  - arp/PickUpCup-train-v0
  - arp/PickUpCup-test-v0
levels: 100
encoder:
  name: mini_clip           # the shipped mini-CLIP
reward:
  name: cosine
  scale: 100.0
instruction: null           # null: each env's instruction
expert: pickup_cup_script
distractor_expert: {name: pickup_cup_script, cup: distractor}
out_dir: runs/pickup_cup/reward_map
plot_levels: 6
