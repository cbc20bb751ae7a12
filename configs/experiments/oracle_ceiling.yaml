# The ceiling of ARP's mechanism (issue 35, item 1): can our return-conditioned policy use a
# perfect reward at all? ARP-DT trained and deployed on the diagnostic oracle reward (minus
# the env's privileged distance to the instructed goal: plugins/rewards/oracle.py) beside
# ARP-DT on the frozen mini-CLIP reward and InstructRL, scored on the DEV levels of the test
# envs (200000-200999: arp/*-dev-v0; design choices are made there, never on test levels).
#   arp experiment --config configs/experiments/oracle_ceiling.yaml --config configs/experiments/scales/learn.yaml
# No augmentation on CoinRun here (paper_main adds it): the question is the policy's, and
# every method trains on the same frames. The methods' configs ship R scale 0.1 since this
# measurement; the rows without "R scale" in their name keep the scale 1 they were measured at.
title: The oracle ceiling (diagnostic; dev levels of the test envs)
notes: >-
  Diagnostic, not a result of the paper: "ARP-DT (oracle)" is labelled and deployed with the
  env's privileged goal distance (mazes: BFS path length to the instructed goal; CoinRun: the
  runner's distance to the goal object), which no deployed agent can see. Its gain over
  InstructRL bounds what any reward can do through the return-to-go with this policy and these
  demonstrations. The "test" columns are the dev levels of each test env (arp/*-dev-v0, levels
  200000-200999), where designs are chosen; the test levels are not played here.
out_dir: runs/experiments/oracle_ceiling
data_dir: data/experiments/oracle_ceiling
ledger_dir: docs/results/oracle_ceiling  # results ledger and report (committed)
seeds: [0, 1, 2]
accelerator: auto
tasks:
  Maze I:
    data: configs/tasks/maze_i/data.yaml
    fit: configs/tasks/maze_i/fit.yaml
    envs: {train: arp/MazeI-train-v0, test: arp/MazeI-dev-v0}
  Maze III:
    data: configs/tasks/maze_ii/data.yaml
    fit: configs/tasks/maze_ii/fit.yaml
    envs: {train: arp/MazeII-train-v0, test: arp/MazeIII-dev-v0}
  Maze I (Boltzmann demos):         # issue 35, item 2: demos whose returns the frame does
    data: configs/tasks/maze_i/data_boltzmann.yaml  # not determine (detours of many steps)
    fit: configs/tasks/maze_i/fit.yaml
    envs: {train: arp/MazeI-train-v0, test: arp/MazeI-dev-v0}
  Maze I (PPO demos):               # issue 35, item 2: the RL expert's sampled rollouts
    data: configs/tasks/maze_i/data_ppo.yaml  # (arp train-expert --config configs/tasks/maze_i/ppo.yaml first)
    fit: configs/tasks/maze_i/fit.yaml
    envs: {train: arp/MazeI-train-v0, test: arp/MazeI-dev-v0}
    score_expert: maze_bfs          # the exact planner normalizes, not the PPO agent (the
                                    # Boltzmann expert above succeeds on every level, as it does)
  CoinRun-bluegem:
    data: configs/tasks/coinrun/data.yaml
    fit: configs/tasks/coinrun/fit.yaml
    envs: {train: arp/CoinRun-train-v0, test: arp/CoinRunBluegem-dev-v0}
    return_weight: 0.01             # lambda, appendix A: 0.01 CoinRun, 0.001 Maze
labels:
  oracle: {reward: {name: oracle}}  # diagnostic: the env's privileged goal distance
  # the same without the public code's min shift: R_t = -sum of distances, highest for the
  # shortest way to the goal (with the shift, every step adds r - m >= 0, so a longer
  # episode has the higher return)
  oracle_unshifted: {reward: {name: oracle}, subtract_min: false}
methods:
  InstructRL: configs/methods/instructrl.yaml
  ARP-DT:
    config: configs/methods/arp_dt.yaml
    overrides: {model.init_args.return_loss.scale: 1.0}
  ARP-DT (R scale 0.1):              # returns enter the model x 10 (return_factors.yaml:
    config: configs/methods/arp_dt.yaml  # on the Boltzmann demos the return is then read)
    overrides: {model.init_args.return_loss.scale: 0.1}
  ARP-DT (oracle):
    config: configs/methods/arp_dt.yaml
    label: oracle
    overrides: {model.init_args.return_loss.scale: 1.0}
  ARP-DT (oracle, R scale 0.1):
    config: configs/methods/arp_dt.yaml
    label: oracle
    overrides: {model.init_args.return_loss.scale: 0.1}
  ARP-DT (oracle, unshifted):
    config: configs/methods/arp_dt.yaml
    label: oracle_unshifted
    overrides: {model.init_args.return_loss.scale: 1.0}
orderings:
  - order: ARP-DT (oracle) > InstructRL
    claim: a perfect reward through the return-to-go beats text conditioning on the dev levels
  - order: ARP-DT (oracle) > ARP-DT
    claim: the oracle reward beats the frozen mini-CLIP reward on the dev levels
