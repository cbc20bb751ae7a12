# Cycle-consistency of the policies' hidden states (section 4.5, Table 3): on 10 CoinRun test
# levels, each level's first success and first failure among sampled rollouts; the last 10
# steps of (succ, succ) and (fail, fail) pairs across levels and (succ, fail) pairs within a
# level.
#   arp experiment --config configs/experiments/cycle_consistency.yaml --config configs/experiments/scales/cpu.yaml
# The agents are paper_main's CoinRun agents (the paper measures the agents of its main
# results): the same runs and stores folders and the same CoinRun task, so that its fits are
# paper_main's, made once.
title: Cycle-consistency of hidden states (paper, section 4.5, Table 3)
notes: >-
  InstructRL, ARP-DT and ARP-DT+ on CoinRun; higher is better for the pairs across levels,
  lower for (succ, fail) within a level. Levels where the policy never succeeds (or never
  fails) in `attempts` tries give no within-level pair.
out_dir: runs/experiments/paper_main    # paper_main's: its agents
data_dir: data/experiments/paper_main
ledger_dir: docs/results/cycle_consistency  # results ledger and report (committed)
seeds: [0, 1, 2]
accelerator: auto
cycle: {levels: 10, attempts: 8, last_steps: 10}
return_sensitivity: 1024
tasks:
  CoinRun:                          # paper_main's CoinRun, augmentation and all
    data: configs/tasks/coinrun/data.yaml
    fit: configs/tasks/coinrun/fit.yaml
    finetune: configs/tasks/coinrun/finetune.yaml
    envs: {train: arp/CoinRun-train-v0, test: arp/CoinRun-test-v0}
    return_weight: 0.01
    methods:
      InstructRL: configs/tasks/coinrun/augment.yaml
      ARP-DT: configs/tasks/coinrun/augment.yaml
      ARP-DT+: configs/tasks/coinrun/augment.yaml
methods:
  InstructRL:
    config: configs/methods/instructrl.yaml
    paper:
      CoinRun: {succ_succ_across_levels: 22.66 ± 4.26, fail_fail_across_levels: 14.12 ± 2.18,
                succ_fail_within_level: 35.09 ± 2.05, source: Table 3}
  ARP-DT:
    config: configs/methods/arp_dt.yaml
    paper:
      CoinRun: {succ_succ_across_levels: 24.75 ± 1.91, fail_fail_across_levels: 24.95 ± 0.46,
                succ_fail_within_level: 30.18 ± 1.21, source: Table 3}
  ARP-DT+:
    config: configs/methods/arp_dt_plus.yaml
    paper:
      CoinRun: {succ_succ_across_levels: 29.07 ± 1.39, fail_fail_across_levels: 24.29 ± 0.90,
                succ_fail_within_level: 5.65 ± 0.25, source: Table 3}
orderings:
  - order: ARP-DT+ < InstructRL
    metric: cycle/succ_fail_within_level
    claim: (succ, fail) cycle-consistency is lower for ARP-DT+ than for InstructRL (Table 3)
