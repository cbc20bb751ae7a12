# Fine-tuning objectives (section 4.6, Table 5): ARP-DT on CoinRun with rewards from the
# frozen encoder, adapters fine-tuned with L_IDM only, L_VIP only, and both.
#   arp experiment --config configs/experiments/ablation_finetune.yaml --config configs/experiments/scales/cpu.yaml
title: Fine-tuning objectives (paper, section 4.6, Table 5)
notes: >-
  One policy (ARP-DT, lambda 0.01) trained on returns from four reward models: the frozen
  mini-CLIP, and CLIP-Adapters fine-tuned with L_IDM only (beta * L_IDM), L_VIP only
  (beta = 0) and L_VIP + 1.5 L_IDM.
out_dir: runs/experiments/ablations    # shared by the ablations: one CoinRun / Maze dataset,
data_dir: data/experiments/ablations   # label and fine-tuning for all of them
ledger_dir: docs/results/ablation_finetune  # results ledger and report (committed)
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
labels:
  arp_plus_idm: {finetune: {model.init_args.vip_weight: 0.0}}
  arp_plus_vip: {finetune: {model.init_args.beta: 0.0}}
methods:
  none:
    config: configs/methods/arp_dt.yaml
    paper: {CoinRun: {train: 89.58 ± 2.08, test: 63.32 ± 2.01, source: Table 5}}
  IDM only:
    config: configs/methods/arp_dt_plus.yaml
    label: arp_plus_idm
    paper: {CoinRun: {train: 89.24 ± 6.01, test: 67.34 ± 2.66, source: Table 5}}
  VIP only:
    config: configs/methods/arp_dt_plus.yaml
    label: arp_plus_vip
    paper: {CoinRun: {train: 90.28 ± 2.17, test: 70.35 ± 1.01, source: Table 5}}
  both:
    config: configs/methods/arp_dt_plus.yaml
    paper: {CoinRun: {train: 90.28 ± 1.59, test: 72.36 ± 3.48, source: Table 5}}
orderings:
  - order: none < IDM only < VIP only < both
    claim: "fine-tuning: none < IDM < VIP < both on the test env (Table 5)"
