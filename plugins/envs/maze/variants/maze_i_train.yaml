# Maze I, training distribution: the cheese is always in the top-right corner.
id: arp/MazeI-train-v0
instruction: Navigate a maze to collect the yellow cheese.
objects:
  - {shape: cheese, colour: yellow, place: top-right, goal: true}
start: bottom-left
maze_size: [5, 13]
start_level: 0
num_levels: 500
max_episode_steps: 500
