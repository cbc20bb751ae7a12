# Pick Up Cup, the dev split's held-out side (issue 23): the red cup in the 20% of the
# table beyond arp/PickUpCup-dev-near-v0's 60%, still on the robot's side of the cyan line
# (the training distribution's 80%), on levels of their own. An agent trained on dev-near
# demonstrations is scored here as the paper's agents are on the test region.
id: arp/PickUpCup-dev-far-v0
instruction: grasp the red cup and lift it off the surface with the robotic arm.
target: {colours: [red], region: [0.6, 0.8]}
distractor: {colours: [blue, green, yellow, purple, white], region: [0.0, 1.0]}
border: 0.8
camera: {target: [0.45, 0.0, 0.12], distance: 1.0, yaw: 90, pitch: -45, fov: 50}
frame_size: 64
arm_meshes: simple
lift_height: 0.1
start_level: 300000
num_levels: 0
max_episode_steps: 50
