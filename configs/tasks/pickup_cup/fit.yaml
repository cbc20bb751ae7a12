# Pick Up Cup's fits of ARP-RSSM, ARP-RSSM+ and the RSSM baseline (configs/methods/). The paper
# gives no schedule for its RSSM; gradient clipping at 100 is DreamerV2's for the world model.
# Rollout evaluation on the train and test regions every 25 epochs and at the end.
#   arp fit --config configs/tasks/pickup_cup/fit.yaml --config configs/methods/arp_rssm.yaml
seed_everything: 0
trainer:
  accelerator: cpu
  devices: 1
  max_epochs: 100
  gradient_clip_val: 100.0
  log_every_n_steps: 10
  logger: ../../logger/tensorboard.yaml
  callbacks:
    # the final model, plus last.ckpt after every epoch: `--ckpt_path last` resumes a stopped fit
    # in the same run folder and TensorBoard version
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint
      init_args:
        save_last: true
    - evaluation.yaml
data:
  class_path: arp_lightning.data.datamodule.TrajectoryDataModule
  init_args:
    train: data/pickup_cup/train.h5          # data.yaml's out_dir (arp experiment: its own stores)
    val: data/pickup_cup/val.h5
    num_workers: 2
