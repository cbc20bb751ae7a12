# An RL expert for Maze I (paper section 4.1: the Procgen demonstrations are sampled rollouts
# of RL agents): PPO (stable-baselines3, CnnPolicy) on the 500 training levels, resumable.
#   arp train-expert --config configs/tasks/maze_i/ppo.yaml
# Rerun the same command to resume from runs/experts/ppo/maze_i/last.zip (a kill leaves the
# previous checkpoint); progress.json there has the timesteps, wall seconds and the success
# rate of the last 100 training episodes; TensorBoard logs in runs/experts/ppo/maze_i/tensorboard.
# Then collect sampled demonstrations: configs/tasks/maze_i/data_ppo.yaml.
#
# Budget: 10M timesteps. Procgen's easy-mode benchmark gives PPO 25M timesteps for every game
# (Cobbe et al. 2020), maze among the quickest to learn; Maze I is easier than Procgen's maze:
# the cheese is always in the top-right corner and the mouse starts bottom-left, mazes are
# 5-13 tiles, and a random policy already succeeds in ~30% of its 500-step episodes (the
# first checkpoints of a run), so the sparse reward is found from the start. 10M is
# 40% of Procgen's budget; at 720-890 steps/s (one torch thread beside other jobs on the
# 2-core dev box) that is about 3.5 h, over sessions. If progress.json's success_rate is
# already high at 5M, stop there; a larger total_timesteps extends a finished run.
env: arp/MazeI-train-v0
out_dir: runs/experts/ppo/maze_i
env_kwargs: {frame_size: 64}
total_timesteps: 10000000
checkpoint_every: 500000      # ppo_<timesteps>_steps.zip (7.4 MB each) and last.zip
seed: 0
device: auto                  # a GPU where there is one (the env steps on the CPU)
ppo:                          # Procgen's PPO (Cobbe et al. 2020) with 16 envs, not 64
  n_envs: 16
  n_steps: 256                # a rollout: 16 x 256 = 4096 samples
  batch_size: 512             # 8 minibatches per rollout
  n_epochs: 3
  learning_rate: 5.0e-4
  gamma: 0.999
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.01
