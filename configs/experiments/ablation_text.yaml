# Instruction vs random text (appendix E, the text-ablation figure): ARP-DT on Maze I with
# rewards against the task's instruction and against an unrelated sentence
# (configs/rewards/random_text.yaml's).
#   arp experiment --config configs/experiments/ablation_text.yaml --config configs/experiments/scales/cpu.yaml
title: Instruction vs random text (paper, appendix E)
notes: >-
  The paper's random text is "NeurIPS 2023 will be held again at the New Orleans Ernest N.
  Morial Convention Center"; ours is the sentence of configs/rewards/random_text.yaml. The
  paper shows this ablation only as a figure, so there is no paper column.
out_dir: runs/experiments/ablations    # shared by the ablations: one CoinRun / Maze dataset,
data_dir: data/experiments/ablations   # label and fine-tuning for all of them
ledger_dir: docs/results/ablation_text  # results ledger and report (committed)
seeds: [0, 1, 2]
accelerator: auto
return_sensitivity: 1024
tasks:
  Maze I:
    data: configs/tasks/maze_i/data.yaml
    fit: configs/tasks/maze_i/fit.yaml
    finetune: configs/tasks/maze_i/finetune.yaml
labels:
  random_text: {instruction: The weather is sunny and the sky is blue.}
methods:
  ARP-DT (instruction): configs/methods/arp_dt.yaml
  ARP-DT (random text):
    config: configs/methods/arp_dt.yaml
    label: random_text
orderings:
  - order: ARP-DT (instruction) > ARP-DT (random text)
    claim: the instruction's reward beats random text's on the test env
  - order: ARP-DT (instruction) > ARP-DT (random text)
    metric: train/expert_normalized_score
    claim: the instruction's reward beats random text's on the train env
