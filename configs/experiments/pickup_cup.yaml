# The manipulation task (section 4.2, Figure 5; appendix D): ARP-RSSM and ARP-RSSM+ against
# the RSSM baseline (MV-MWM-like: the same world model without R_t in the posterior) on Pick
# Up Cup, train region (the cup in 80% of the table) and test region (the other 20%), 4 seeds
# as in the paper (Figure 5), as the paper ran it:
# - the demonstrations mix clean ones with recoveries from a missed grasp, an approach that
#   stopped short or overshot, and record the wrist camera beside the front one; episodes
#   allow 50 keypoint moves, room to retry (configs/tasks/pickup_cup/data_recovery.yaml);
# - every world model reads the front frames through MV-MWM's multi-view masked autoencoder,
#   pretrained once per dataset on both cameras (the task's `pretrain`: the job
#   "pretrain pickup_cup representation", configs/tasks/pickup_cup/mvmae.yaml, whose final
#   checkpoint goes to each fit's model.init_args.vision.mvmae_checkpoint) and fine-tuned with the
#   world model (configs/tasks/pickup_cup/mvmae_encoder.yaml over each method's config);
# - colour jitter on the world models' frames (the method configs), the 50% return quantile.
#   arp experiment --config configs/experiments/pickup_cup.yaml --config configs/experiments/scales/cpu.yaml
# The RSSM reads pixels itself, so the labels cache no features; the return loss keeps the
# paper's weight 1 (no task lambda). The target return at deployment is the 50% quantile
# of the training returns (appendix D; the task's `quantile`, as configs/tasks/pickup_cup/evaluate.yaml),
# not the 90% of the Procgen tasks.
title: Pick Up Cup (paper, section 4.2, Figure 5)
notes: >-
  RSSM (no return), ARP-RSSM (returns of the frozen mini-CLIP) and ARP-RSSM+ (returns of
  CLIP-Adapters fine-tuned with L_VIP + beta L_IDM, a continuous IDM head). The paper shows
  the success rates in its Figure 5 (about 20%, 20% and 50.9% on the test region).
out_dir: runs/experiments/pickup_cup
data_dir: data/experiments/pickup_cup
ledger_dir: docs/results/pickup_cup  # results ledger and report (committed)
seeds: [0, 1, 2, 3]         # the paper's four (Figure 5)
accelerator: auto
tasks:
  Pick Up Cup:
    data: configs/tasks/pickup_cup/data_recovery.yaml
    fit: configs/tasks/pickup_cup/fit.yaml
    finetune: configs/tasks/pickup_cup/finetune.yaml
    pretrain:               # MV-MWM's representation, once for every fit on this dataset
      config: configs/tasks/pickup_cup/mvmae.yaml
      into: model.init_args.vision.mvmae_checkpoint
    envs: {train: arp/PickUpCup-train-v0, test: arp/PickUpCup-test-v0}
    quantile: 0.5           # appendix D: the 50% quantile on RLBench
    overrides:              # the world models' own learning rate at every scale (a scale's
      model.init_args.optim.lr: 0.001  # fit_overrides are the Decision Transformers' recipe): at
                            # the configs' 3e-4 the world models had not learnt to read the cup's
                            # place after the learn scale's 1,200 steps on these jittered
                            # recovery demos; at 1e-3 they do by about 600 (bench/RESULTS.md,
                            # "Why the training region collapsed")
    step_budget: 2          # twice a scale's max_steps (the learn scale's 1,200): after 1,200
                            # steps at 1e-3 the policy's first move was still 2.1 / 2.7 cm off
                            # (a grasp needs about 2 along the table) and the training region at
                            # 0.40, its action loss still falling
methods:
  RSSM:
    config: [configs/methods/rssm.yaml, configs/tasks/pickup_cup/mvmae_encoder.yaml]
    paper: {Pick Up Cup: {test: about 20, source: Figure 5}}
  ARP-RSSM:
    config: [configs/methods/arp_rssm.yaml, configs/tasks/pickup_cup/mvmae_encoder.yaml]
    paper: {Pick Up Cup: {test: about 20, source: Figure 5}}
  ARP-RSSM+:
    config: [configs/methods/arp_rssm_plus.yaml, configs/tasks/pickup_cup/mvmae_encoder.yaml]
    paper: {Pick Up Cup: {test: 50.9, source: Figure 5}}
orderings:
  - order: RSSM < ARP-RSSM+
    claim: "ARP-RSSM+ beats the RSSM baseline on the test region (Figure 5)"
  - order: ARP-RSSM < ARP-RSSM+
    claim: "the fine-tuned reward (ARP-RSSM+) beats the frozen one (ARP-RSSM) on the test region (Figure 5)"
