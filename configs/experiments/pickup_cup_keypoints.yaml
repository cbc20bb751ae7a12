# configs/experiments/pickup_cup.yaml (section 4.2, Figure 5; appendix D: ARP-RSSM and
# ARP-RSSM+ against the RSSM baseline, 4 seeds, the recovery demos, colour jitter, the 50%
# return quantile) with the frame encoder that the dev split chose for the test region in
# place of MV-MWM's multi-view autoencoder: the conv encoder with 16 spatial-softmax keypoints,
# trained on frames shifted by up to 8 pixels (configs/tasks/pickup_cup/keypoints_encoder.yaml over
# each method's config). On the dev split (configs/tasks/pickup_cup/data_dev.yaml: demos with the cup
# in the robot's 60% of the table, scored on the 20% beyond, all inside the training region)
# it is the one design whose first move reaches a part of the table that no demonstration
# shows; with the multi-view autoencoder, as with the plain conv encoder, every world model's
# first move on the test region is the mean move (bench/RESULTS.md, "The restarted run" and
# "A dev split"). No pretraining; its own folders and ledger.
#   arp experiment --config configs/experiments/pickup_cup_keypoints.yaml --config configs/experiments/scales/learn.yaml
title: Pick Up Cup, keypoint encoder (paper, section 4.2, Figure 5)
notes: >-
  RSSM (no return), ARP-RSSM (returns of the frozen mini-CLIP) and ARP-RSSM+ (returns of
  CLIP-Adapters fine-tuned with L_VIP + beta L_IDM, a continuous IDM head). The paper shows
  the success rates in its Figure 5 (about 20%, 20% and 50.9% on the test region).
out_dir: runs/experiments/pickup_cup_keypoints
data_dir: data/experiments/pickup_cup_keypoints
ledger_dir: docs/results/pickup_cup_keypoints  # results ledger and report (committed)
seeds: [0, 1, 2, 3]         # the paper's four (Figure 5)
accelerator: auto
tasks:
  Pick Up Cup:
    data: configs/tasks/pickup_cup/data_recovery.yaml
    fit: configs/tasks/pickup_cup/fit.yaml
    finetune: configs/tasks/pickup_cup/finetune.yaml
    envs: {train: arp/PickUpCup-train-v0, test: arp/PickUpCup-test-v0}
    quantile: 0.5           # appendix D: the 50% quantile on RLBench
    overrides:              # as configs/experiments/pickup_cup.yaml (its comments say why)
      model.init_args.optim.lr: 0.001
    step_budget: 2
methods:
  RSSM:
    config: [configs/methods/rssm.yaml, configs/tasks/pickup_cup/keypoints_encoder.yaml]
    paper: {Pick Up Cup: {test: about 20, source: Figure 5}}
  ARP-RSSM:
    config: [configs/methods/arp_rssm.yaml, configs/tasks/pickup_cup/keypoints_encoder.yaml]
    paper: {Pick Up Cup: {test: about 20, source: Figure 5}}
  ARP-RSSM+:
    config: [configs/methods/arp_rssm_plus.yaml, configs/tasks/pickup_cup/keypoints_encoder.yaml]
    paper: {Pick Up Cup: {test: 50.9, source: Figure 5}}
orderings:
  - order: RSSM < ARP-RSSM+
    claim: "ARP-RSSM+ beats the RSSM baseline on the test region (Figure 5)"
  - order: ARP-RSSM < ARP-RSSM+
    claim: "the fine-tuned reward (ARP-RSSM+) beats the frozen one (ARP-RSSM) on the test region (Figure 5)"
