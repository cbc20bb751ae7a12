# Maze II training distribution (also Maze III's): a yellow diagonal line anywhere.
id: arp/MazeII-train-v0
instruction: Navigate a maze to collect the line.
objects:
  - {shape: diagonal_line, colour: yellow, place: random, goal: true}
start: bottom-left
maze_size: [5, 13]
start_level: 0
num_levels: 500
max_episode_steps: 500
