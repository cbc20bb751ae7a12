# Pick Up Cup, the dev split's training side (issue 23): the red cup in the robot's 60% of
# the table, inside the training distribution's 80%. With arp/PickUpCup-dev-far-v0 (the
# 20% beyond it, still inside the 80%) it measures how far a design extrapolates to a part
# of the table no demonstration shows, as the test region asks, without the test levels:
# design choices for the test region are made here (bench/RESULTS.md, "A dev split").
id: arp/PickUpCup-dev-near-v0
instruction: grasp the red cup and lift it off the surface with the robotic arm.
target: {colours: [red], region: [0.0, 0.6]}
distractor: {colours: [blue, green, yellow, purple, white], region: [0.0, 1.0]}
border: 0.8
camera: {target: [0.45, 0.0, 0.12], distance: 1.0, yaw: 90, pitch: -45, fov: 50}
frame_size: 64
arm_meshes: simple
lift_height: 0.1
start_level: 0
num_levels: 500
max_episode_steps: 50
