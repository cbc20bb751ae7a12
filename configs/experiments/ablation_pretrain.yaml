# Pre-trained representations (section 4.6, Table 4): ARP-DT+ whose reward model is the
# pretrained mini-CLIP with fine-tuned CLIP-Adapters, against ARP-DT+ (scratch), whose reward
# model starts from random mini-CLIP weights and is trained with the same VIP + IDM objectives.
#   arp experiment --config configs/experiments/ablation_pretrain.yaml --config configs/experiments/scales/cpu.yaml
title: Pre-trained multimodal representations (paper, section 4.6, Table 4)
notes: >-
  ARP-DT+ (scratch) fine-tunes the same CLIP-Adapters (L_VIP + beta L_IDM) over a mini-CLIP
  with random weights, so its reward owes nothing to pre-training (nor the maze adapters'
  agent-centred pools, which read the pretrained mini-CLIP's agent-locating head); the
  policy's own observation features are the pretrained encoder's in both rows (only the
  reward differs).
out_dir: runs/experiments/ablations    # shared by the ablations: one CoinRun / Maze dataset,
data_dir: data/experiments/ablations   # label and fine-tuning for all of them
ledger_dir: docs/results/ablation_pretrain  # results ledger and report (committed)
seeds: [0, 1, 2]
accelerator: auto
return_sensitivity: 1024
tasks:
  CoinRun:
    data: configs/tasks/coinrun/data.yaml
    fit: configs/tasks/coinrun/fit.yaml
    finetune: configs/tasks/coinrun/finetune.yaml
    envs: {train: arp/CoinRun-train-v0, test: arp/CoinRun-test-v0}
    return_weight: 0.01
  Maze I:
    data: configs/tasks/maze_i/data.yaml
    fit: configs/tasks/maze_i/fit.yaml
    finetune: configs/tasks/maze_i/finetune.yaml
  Maze II:
    data: configs/tasks/maze_ii/data.yaml
    fit: configs/tasks/maze_ii/fit.yaml
    finetune: configs/tasks/maze_ii/finetune.yaml
labels:
  arp_plus_scratch:             # random weights have no agent-locating head to pool around
    finetune: {model.init_args.encoder: {name: mini_clip, checkpoint: null},
               model.init_args.adapter.centred_widths: []}
methods:
  ARP-DT+:
    config: configs/methods/arp_dt_plus.yaml
    paper:
      CoinRun: {train: 90.28 ± 1.59, test: 72.36 ± 3.48, source: Table 4}
      Maze I: {train: 75.47 ± 2.33, test: 36.13 ± 0.78, source: Table 4}
      Maze II: {train: 64.18 ± 3.62, test: 40.95 ± 2.97, source: Table 4}
  ARP-DT+ (scratch):
    config: configs/methods/arp_dt_plus.yaml
    label: arp_plus_scratch
    paper:
      CoinRun: {train: 77.08 ± 1.04, test: 62.48 ± 5.32, source: Table 4}
      Maze I: {train: 18.87 ± 5.87, test: 32.52 ± 2.71, source: Table 4}
      Maze II: {train: 22.51 ± 9.78, test: 37.62 ± 8.73, source: Table 4}
orderings:
  - order: ARP-DT+ > ARP-DT+ (scratch)
    claim: pre-training helps on the test envs (Table 4)
  - order: ARP-DT+ > ARP-DT+ (scratch)
    metric: train/expert_normalized_score
    claim: pre-training helps on the train envs, most on the mazes (Table 4)
