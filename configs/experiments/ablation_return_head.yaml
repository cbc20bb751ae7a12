# Return prediction (appendix E, Tables 7 and 8): ARP-DT and ARP-DT+ with the
# return-prediction loss (lambda = 0.01 on CoinRun) and without it (lambda = 0, Table 7), and
# at lambda 0.001, 0.1 and 1 (Table 8).
#   arp experiment --config configs/experiments/ablation_return_head.yaml --config configs/experiments/scales/cpu.yaml
title: Return prediction and its weight (paper, appendix E, Tables 7 and 8)
notes: >-
  lambda weighs MSE(R_hat_t, R_t) in L = CE(a_t) + lambda MSE (appendix A); lambda = 0 trains
  no return head. Both with the frozen encoder's rewards (ARP-DT) and the fine-tuned ones
  (ARP-DT+). The paper's Table 7: with the return head the fine-tuned reward helps (72.36
  against 63.32), without it it does not (56.28 against 56.32); Table 8: test success hardly
  moves with lambda.
out_dir: runs/experiments/ablations    # shared by the ablations: one CoinRun / Maze dataset,
data_dir: data/experiments/ablations   # label and fine-tuning for all of them
ledger_dir: docs/results/ablation_return_head  # results ledger and report (committed)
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
methods:
  ARP-DT (lambda 0):
    config: configs/methods/arp_dt.yaml
    overrides: {model.init_args.return_loss.weight: 0.0}
    paper: {CoinRun: {train: 90.28 ± 4.21, test: 56.32 ± 3.55, source: Table 7}}
  ARP-DT:
    config: configs/methods/arp_dt.yaml
    paper: {CoinRun: {train: 89.58 ± 2.08, test: 63.32 ± 2.01, source: Table 7}}
  ARP-DT+ (lambda 0):
    config: configs/methods/arp_dt_plus.yaml
    overrides: {model.init_args.return_loss.weight: 0.0}
    paper: {CoinRun: {train: 92.01 ± 3.18, test: 56.28 ± 2.01, source: Table 7}}
  ARP-DT+:
    config: configs/methods/arp_dt_plus.yaml
    paper: {CoinRun: {train: 90.28 ± 1.59, test: 72.36 ± 3.48, source: Table 7}}
  ARP-DT (lambda 0.001):
    config: configs/methods/arp_dt.yaml
    overrides: {model.init_args.return_loss.weight: 0.001}
    paper: {CoinRun: {train: 89.93 ± 3.94, test: 62.65 ± 10.12, source: Table 8}}
  ARP-DT+ (lambda 0.001):
    config: configs/methods/arp_dt_plus.yaml
    overrides: {model.init_args.return_loss.weight: 0.001}
    paper: {CoinRun: {train: 85.42 ± 1.80, test: 71.69 ± 5.71, source: Table 8}}
  ARP-DT (lambda 0.1):
    config: configs/methods/arp_dt.yaml
    overrides: {model.init_args.return_loss.weight: 0.1}
    paper: {CoinRun: {train: 87.15 ± 2.62, test: 62.65 ± 10.31, source: Table 8}}
  ARP-DT+ (lambda 0.1):
    config: configs/methods/arp_dt_plus.yaml
    overrides: {model.init_args.return_loss.weight: 0.1}
    paper: {CoinRun: {train: 85.76 ± 3.18, test: 73.37 ± 3.48, source: Table 8}}
  ARP-DT (lambda 1):
    config: configs/methods/arp_dt.yaml
    overrides: {model.init_args.return_loss.weight: 1.0}
    paper: {CoinRun: {train: 87.15 ± 4.70, test: 61.64 ± 6.38, source: Table 8}}
  ARP-DT+ (lambda 1):
    config: configs/methods/arp_dt_plus.yaml
    overrides: {model.init_args.return_loss.weight: 1.0}
    paper: {CoinRun: {train: 81.25 ± 1.04, test: 73.37 ± 2.66, source: Table 8}}
orderings:
  - order: ARP-DT > ARP-DT (lambda 0)
    claim: the return head helps (frozen encoder, Table 7)
  - order: ARP-DT+ > ARP-DT+ (lambda 0)
    claim: the return head helps (fine-tuned encoder, Table 7)
  - order: ARP-DT+ > ARP-DT
    claim: with the return head, the fine-tuned reward helps (Table 7, 72.36 against 63.32)
  - order: ARP-DT+ (lambda 0) <= ARP-DT (lambda 0)
    claim: without it, the fine-tuned reward does not help (Table 7, 56.28 against 56.32)
