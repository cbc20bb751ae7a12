# A pilot on the dev split (issue 23): can ARP's return steer a world model when it carries
# information the frame does not? On the expert demos of every Pick Up Cup experiment each move
# follows from the frame, and the world models ignore R_t (bench/bench_return_sensitivity.py:
# another window's returns move the last action 0.08 cm, its frames 10 cm). Here the same
# recipe is trained on configs/tasks/pickup_cup/data_dev.yaml's expert demos and on
# configs/tasks/pickup_cup/data_dev_mixed.yaml's, where a quarter of the episodes lift the
# distractor: from the first frame alone a policy cannot tell which cup to lift, and only the
# return (the frozen mini-CLIP's reward summed) tells the episodes apart. If the return steers,
# ARP-RSSM on the mixed demos lifts the distractor less often than the RSSM baseline on them.
# Not the paper's setting (its demonstrations are all expert ones). "train" below is dev-near
# (the demos' levels), "test" is dev-far (the 20% of the training region beyond them); the
# test region is never read.
#   arp experiment --config configs/experiments/pickup_cup_mixed_pilot.yaml --config configs/experiments/scales/learn.yaml
title: Pick Up Cup dev split, expert against mixed demonstrations (pilot)
notes: >-
  RSSM (no return) and ARP-RSSM (returns of the frozen mini-CLIP), keypoint encoder, on the dev
  split's expert demos and on mixed ones in which a quarter of the episodes lift the
  distractor. Train = dev-near (the demonstrations' levels), test = dev-far; the test region is
  never read. Not an experiment of the paper.
out_dir: runs/experiments/pickup_cup_mixed_pilot
data_dir: data/experiments/pickup_cup_mixed_pilot
ledger_dir: docs/results/pickup_cup_mixed_pilot  # results ledger and report (committed)
seeds: [0, 1, 2, 3]         # as configs/experiments/pickup_cup.yaml (the paper's four, Figure 5)
accelerator: auto
tasks:
  Dev expert demos:
    data: configs/tasks/pickup_cup/data_dev.yaml
    fit: configs/tasks/pickup_cup/fit.yaml
    envs: {train: arp/PickUpCup-dev-near-v0, test: arp/PickUpCup-dev-far-v0}
    quantile: 0.5           # as configs/experiments/pickup_cup.yaml (appendix D)
    overrides:              # as configs/experiments/pickup_cup.yaml (its comments say why)
      model.init_args.optim.lr: 0.001
    step_budget: 2
  Dev mixed demos:
    data: configs/tasks/pickup_cup/data_dev_mixed.yaml
    fit: configs/tasks/pickup_cup/fit.yaml
    envs: {train: arp/PickUpCup-dev-near-v0, test: arp/PickUpCup-dev-far-v0}
    quantile: 0.5
    overrides:
      model.init_args.optim.lr: 0.001
    step_budget: 2
methods:
  RSSM:
    config: [configs/methods/rssm.yaml, configs/tasks/pickup_cup/keypoints_encoder.yaml]
  ARP-RSSM:
    config: [configs/methods/arp_rssm.yaml, configs/tasks/pickup_cup/keypoints_encoder.yaml]
orderings:
  - order: ARP-RSSM < RSSM
    metric: train/goal_misgeneralization
    tasks: [Dev mixed demos]
    claim: "on mixed demos the return steers ARP-RSSM away from the distractor (dev-near)"
  - order: ARP-RSSM < RSSM
    metric: test/goal_misgeneralization
    tasks: [Dev mixed demos]
    claim: "on mixed demos the return steers ARP-RSSM away from the distractor (dev-far)"
