# Pick Up Cup demonstrations as the paper's agents need them (issue 23; section 4.2, appendix D):
# recoveries and the wrist camera. As data_cpu.yaml (1000 train episodes), but
# - perturbed_fraction: half of the levels (drawn from each level's seed) have one of the
#   expert's keypoints replaced by a mistake, a missed grasp (it descends beside the cup and
#   closes on nothing), an approach that stopped short or one that overshot (kinds drawn
#   evenly), and the expert then re-plans from where the gripper is; the other half are the
#   clean 4-move demos. Unlike data_dart.yaml's approach noise (every episode), the mistakes
#   include a grasp to retry, and half the demos stay clean. The stores keep the move the
#   expert meant beside the mistake it executed (intended_actions: DART's label, what the
#   policies imitate; the world models read the executed moves as their a_t);
# - wrist_camera: the camera on the Panda's hand is recorded beside the front view
#   (views/wrist/ in the stores), for the multi-view representation; the DataModules, the
#   labels and the reward read the front view only;
# - max_episode_steps: the episode limit in keypoint moves (the variants' default, stated so
#   that evaluation of a model trained on these stores plays the same; the paper: 500).
#   arp collect --config configs/tasks/pickup_cup/data_recovery.yaml
env: arp/PickUpCup-train-v0
expert: {name: pickup_cup_script, perturbed_fraction: 0.5}
out_dir: data/pickup_cup_recovery
env_kwargs: {frame_size: 64, wrist_camera: true, max_episode_steps: 50}
splits:
  train: {episodes: 1000, seed: 0}
  val: {episodes: 20, seed: 1, start_level: 500, num_levels: 500}
  test: {env: arp/PickUpCup-test-v0, episodes: 20, seed: 2}
