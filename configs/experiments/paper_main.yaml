# The paper's main results (section 4.1, Figure 3), its generalization tables (section 4.3:
# CoinRun-bluegem, Table 1; Maze III, Table 2) and the goal-conditioned comparison (section
# 4.4, Figure 6): 5 tasks x 6 methods x 3 seeds. Give a scale:
#   arp experiment --config configs/experiments/paper_main.yaml --config configs/experiments/scales/cpu.yaml
#   arp experiment ... --dry_run true        # the jobs, and which are cached
# CoinRun-bluegem scores the CoinRun agents, Maze III the Maze II agents (same dataset, so
# the same fits); their test envs bring their own instruction (section 4.3). CoinRun trains
# InstructRL, ARP-DT and ARP-DT+ with the paper's augmentation (tasks.CoinRun.methods).
title: Main results (paper, sections 4.1, 4.3, 4.4)
notes: >-
  ARP-DT and ARP-DT+ against the text-conditioned InstructRL-style baseline, BC and the
  goal-conditioned GC-InstructRL / GC-DT, on CoinRun, CoinRun-bluegem and Maze I-III. The
  paper prints numbers for CoinRun (Tables 4-5, 7), CoinRun-bluegem (Table 1), Maze III
  (Table 2) and ARP-DT+ on Maze I / II (Table 4); the rest are in its Figures 3 and 6.
out_dir: runs/experiments/paper_main
data_dir: data/experiments/paper_main
ledger_dir: docs/results/paper_main  # results ledger and report (committed)
seeds: [0, 1, 2]
accelerator: auto
return_sensitivity: 1024         # validation windows per return-conditioned agent (section 3.2)
tasks:
  CoinRun: &coinrun
    data: configs/tasks/coinrun/data.yaml
    fit: configs/tasks/coinrun/fit.yaml
    finetune: configs/tasks/coinrun/finetune.yaml
    envs: {train: arp/CoinRun-train-v0, test: arp/CoinRun-test-v0}
    return_weight: 0.01             # lambda, appendix A: 0.01 CoinRun, 0.001 Maze
    methods:                        # over these methods' configs: the paper's colour jitter
      InstructRL: configs/tasks/coinrun/augment.yaml    # and rotation
      ARP-DT: configs/tasks/coinrun/augment.yaml
      ARP-DT+: configs/tasks/coinrun/augment.yaml
  CoinRun-bluegem:
    <<: *coinrun
    envs: {train: arp/CoinRun-train-v0, test: arp/CoinRunBluegem-test-v0}
  Maze I:
    data: configs/tasks/maze_i/data.yaml
    fit: configs/tasks/maze_i/fit.yaml
    finetune: configs/tasks/maze_i/finetune.yaml
  Maze II: &maze_ii
    data: configs/tasks/maze_ii/data.yaml
    fit: configs/tasks/maze_ii/fit.yaml
    finetune: configs/tasks/maze_ii/finetune.yaml
  Maze III:
    <<: *maze_ii
    envs: {train: arp/MazeII-train-v0, test: arp/MazeIII-test-v0}
methods:
  InstructRL:
    config: configs/methods/instructrl.yaml
    paper:
      CoinRun-bluegem: {test: 63.99 ± 3.07, source: Table 1}
      Maze III: {test: 21.21 ± 1.52, source: Table 2}
  ARP-DT:
    config: configs/methods/arp_dt.yaml
    paper:
      CoinRun: {train: 89.58 ± 2.08, test: 63.32 ± 2.01, source: Table 5}
      CoinRun-bluegem: {test: 77.05 ± 2.09, source: Table 1}
      Maze III: {test: 33.33 ± 4.01, source: Table 2}
  ARP-DT+:
    config: configs/methods/arp_dt_plus.yaml
    paper:
      CoinRun: {train: 90.28 ± 1.59, test: 72.36 ± 3.48, source: Table 4}
      CoinRun-bluegem: {test: 79.06 ± 6.69, source: Table 1}
      Maze I: {train: 75.47 ± 2.33, test: 36.13 ± 0.78, source: Table 4}
      Maze II: {train: 64.18 ± 3.62, test: 40.95 ± 2.97, source: Table 4}
      Maze III: {test: 38.38 ± 3.15, source: Table 2}
  BC: configs/methods/bc.yaml
  GC-InstructRL: configs/methods/gc_instructrl.yaml
  GC-DT: configs/methods/gc_dt.yaml
labels:
  goal_image: {reward: {name: goal_image, normalize: false}}   # GC-DT (appendix B)
orderings:
  - order: ARP-DT+ >= ARP-DT > InstructRL
    claim: ARP-DT+ >= ARP-DT > InstructRL on test envs (sections 4.1, 4.3)
  - order: GC-DT > GC-InstructRL
    claim: GC-DT beats GC-InstructRL on test envs (section 4.4)
