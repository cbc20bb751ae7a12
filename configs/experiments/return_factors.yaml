# What makes the policy read its return (issue 35, item 3): on demonstrations whose returns
# the frame does not determine (the Boltzmann expert's, issue 35 item 2), the shipped rewards
# (ARP-DT, ARP-DT+) beside the diagnostic oracle reward, and on the oracle one factor of the
# policy changed at a time, scored on the dev levels of Maze I's test env (arp/MazeI-dev-v0,
# levels 200000-200999).
#   arp experiment --config configs/experiments/return_factors.yaml --config configs/experiments/scales/learn.yaml
# The official ARP code differs from ours in these: its policy encoder is not the reward's
# (here: the IMPALA CNN on pixels), its return embedding has no bias, and it trains 50 epochs
# (the learn scale: 4); the paper's Table 7 varies the return head's weight lambda. R_t also
# enters the model divided by return_loss.scale: the labels' returns span about 0.1 (the
# oracle's, scale 10000), so a 0.1 scale gives the return token the frame tokens' range.
# The methods' configs ship scale 0.1 since this measurement; the rows without "R scale" in
# their name keep the scale 1 they were measured at.
title: What makes ARP-DT read its return (diagnostic; dev levels)
notes: >-
  Diagnostic: on the Boltzmann expert's demonstrations, ARP-DT with the frozen mini-CLIP's
  reward, ARP-DT+ with the fine-tuned one, and ARP-DT on the oracle reward (the env's
  privileged BFS distance to the instructed goal) with one factor of the policy changed at a
  time, so that a return the policy ignores is placed on the reward or on the policy. The "test"
  columns are the dev levels of Maze I's test env (levels 200000-200999); the test levels are
  not played here.
out_dir: runs/experiments/return_factors
data_dir: data/experiments/oracle_ceiling     # the oracle ceiling's stores and labels
ledger_dir: docs/results/return_factors  # results ledger and report (committed)
seeds: [0, 1, 2]
accelerator: auto
tasks:
  Maze I (Boltzmann demos):
    data: configs/tasks/maze_i/data_boltzmann.yaml
    fit: configs/tasks/maze_i/fit.yaml
    finetune: configs/tasks/maze_i/finetune.yaml
    envs: {train: arp/MazeI-train-v0, test: arp/MazeI-dev-v0}
labels:
  oracle: {reward: {name: oracle}}  # diagnostic: the env's privileged goal distance
  # without the public code's min shift: R_t = -(the distances to go), a return that does not
  # count steps (with the shift every step adds r - m >= 0)
  oracle_unshifted: {reward: {name: oracle}, subtract_min: false}
  # the frozen mini-CLIP's reward shifted by its maximum (r - max r <= 0): its return, like
  # the unshifted oracle's (whose maximum is 0, at the goal), falls with the steps to go
  arp_max_shift: {subtract_min: false, subtract_max: true}
methods:
  ARP-DT:                                       # the frozen mini-CLIP's reward
    config: configs/methods/arp_dt.yaml
    overrides: {model.init_args.return_loss.scale: 1.0}
  ARP-DT+:                                      # the fine-tuned CLIP-Adapters' reward
    config: configs/methods/arp_dt_plus.yaml
    overrides: {model.init_args.return_loss.scale: 1.0}
  ARP-DT (R scale 0.1):                          # the shipped rewards' returns (0-0.2 on
    config: configs/methods/arp_dt.yaml         # these demos, the oracle's 0-0.5) x 10
    overrides: {model.init_args.return_loss.scale: 0.1}
  ARP-DT (R scale 0.02):
    config: configs/methods/arp_dt.yaml
    overrides: {model.init_args.return_loss.scale: 0.02}
  ARP-DT+ (R scale 0.1):
    config: configs/methods/arp_dt_plus.yaml
    overrides: {model.init_args.return_loss.scale: 0.1}
  ARP-DT (oracle):
    config: configs/methods/arp_dt.yaml
    label: oracle
    overrides: {model.init_args.return_loss.scale: 1.0}
  ARP-DT (oracle, R scale 0.1):
    config: configs/methods/arp_dt.yaml
    label: oracle
    overrides: {model.init_args.return_loss.scale: 0.1}
  ARP-DT (oracle, unshifted, R scale 0.1):
    config: configs/methods/arp_dt.yaml
    label: oracle_unshifted
    overrides: {model.init_args.return_loss.scale: 0.1}
  ARP-DT (max shift, R scale 0.1):
    config: configs/methods/arp_dt.yaml
    label: arp_max_shift
    overrides: {model.init_args.return_loss.scale: 0.1}
  ARP-DT (R scale 0.1, no return bias, lambda 0.1):  # the factors combined: the official
    config: configs/methods/arp_dt.yaml             # code's return token, Table 7's lambda
    overrides:
      model.init_args.return_loss.scale: 0.1
      model.init_args.return_loss.embedding_bias: false
      model.init_args.return_loss.weight: 0.1
  ARP-DT (oracle, no return bias):
    config: configs/methods/arp_dt.yaml
    label: oracle
    overrides: {model.init_args.return_loss.scale: 1.0, model.init_args.return_loss.embedding_bias: false}
  ARP-DT (oracle, lambda 0.1):
    config: configs/methods/arp_dt.yaml
    label: oracle
    overrides: {model.init_args.return_loss.scale: 1.0, model.init_args.return_loss.weight: 0.1}
  ARP-DT (oracle, IMPALA CNN):
    config: configs/methods/arp_dt.yaml
    label: oracle
    overrides:
      model.init_args.return_loss.scale: 1.0
      model.init_args.obs_encoder: {name: impala_cnn}
      data.init_args.features: null
  ARP-DT (oracle, 3x steps):
    config: configs/methods/arp_dt.yaml
    label: oracle
    overrides: {model.init_args.return_loss.scale: 1.0, trainer.max_steps: 3600}
orderings:
  - order: ARP-DT (oracle, unshifted, R scale 0.1) > ARP-DT (oracle, R scale 0.1)
    claim: a return that does not count steps helps
  - order: ARP-DT (R scale 0.1) > ARP-DT
    claim: the frozen reward's return, brought into the frame tokens' range, helps
  - order: ARP-DT (oracle, R scale 0.1) > ARP-DT (oracle)
    claim: a return token in the frame tokens' range helps
  - order: ARP-DT (oracle, no return bias) > ARP-DT (oracle)
    claim: the official code's bias-free return embedding helps
  - order: ARP-DT (oracle, IMPALA CNN) > ARP-DT (oracle)
    claim: a policy encoder that is not the reward's helps
