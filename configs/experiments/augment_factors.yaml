# What the policy's augmentation does to the use of its return (issue 35, item 3): the
# official ARP code jitters the colours of CoinRun's training frames (hue up to 0.5) and
# rotates them, while the rewards and returns come from the clean frames, so the return
# carries what the pixels no longer do reliably. InstructRL, ARP-DT on the frozen mini-CLIP
# reward and ARP-DT on the diagnostic oracle reward, trained on CoinRun with the paper's
# jitter (hue 0.05) and with the official code's (hue 0.5), scored on the DEV levels of
# CoinRun-bluegem (200000-200999). The same without augmentation is
# configs/experiments/oracle_ceiling.yaml's CoinRun-bluegem row.
#   arp experiment --config configs/experiments/augment_factors.yaml --config configs/experiments/scales/learn.yaml
title: The policy's augmentation and its return (diagnostic; dev levels)
notes: >-
  Diagnostic: CoinRun's policies trained under colour jitter and a 5-degree rotation of the
  frames they read (4 augmented copies of the cached patch tokens per frame), with rewards
  and returns from the clean frames. "hue 0.05" is the paper's jitter (paper_main's
  default), "hue 0.5" the official code's. "ARP-DT (oracle)" is labelled and deployed with
  the env's privileged distance to the goal object. The "test" columns are the dev levels of
  CoinRun-bluegem (arp/CoinRunBluegem-dev-v0, levels 200000-200999); the test levels are not
  played here.
out_dir: runs/experiments/augment_factors
data_dir: data/experiments/augment_factors
ledger_dir: docs/results/augment_factors  # results ledger and report (committed)
seeds: [0, 1, 2]
accelerator: auto
tasks:
  CoinRun-bluegem (hue 0.05): &coinrun
    data: configs/tasks/coinrun/data.yaml
    dataset: coinrun_hue_0_05       # its own label: the augmented token copies differ
    fit: configs/tasks/coinrun/fit.yaml
    envs: {train: arp/CoinRun-train-v0, test: arp/CoinRunBluegem-dev-v0}
    return_weight: 0.01             # lambda, appendix A: 0.01 CoinRun
    methods:
      InstructRL: configs/tasks/coinrun/augment.yaml
      ARP-DT: configs/tasks/coinrun/augment.yaml
      ARP-DT (oracle): configs/tasks/coinrun/augment.yaml
  CoinRun-bluegem (hue 0.5):
    <<: *coinrun
    dataset: coinrun_hue_0_5
    methods:
      InstructRL: configs/tasks/coinrun/augment_hue_0_5.yaml
      ARP-DT: configs/tasks/coinrun/augment_hue_0_5.yaml
      ARP-DT (oracle): configs/tasks/coinrun/augment_hue_0_5.yaml
labels:
  oracle: {reward: {name: oracle}}  # diagnostic: the env's privileged goal distance
methods:                            # R scale 1, as measured (the methods' configs ship 0.1)
  InstructRL: configs/methods/instructrl.yaml
  ARP-DT:
    config: configs/methods/arp_dt.yaml
    overrides: {model.init_args.return_loss.scale: 1.0}
  ARP-DT (oracle):
    config: configs/methods/arp_dt.yaml
    label: oracle
    overrides: {model.init_args.return_loss.scale: 1.0}
orderings:
  - order: ARP-DT > InstructRL
    claim: under the jitter, the frozen reward's return beats text conditioning on the dev levels
  - order: ARP-DT (oracle) > InstructRL
    claim: under the jitter, a perfect reward's return beats text conditioning on the dev levels
