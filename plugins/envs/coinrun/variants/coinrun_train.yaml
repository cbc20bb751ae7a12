# CoinRun, training distribution: the yellow coin always at the far right end of the level.
id: arp/CoinRun-train-v0
instruction: The goal is to collect the coin.
goal: {shape: coin, colour: yellow, place: far-right}
start_level: 0
num_levels: 500
max_episode_steps: 500
