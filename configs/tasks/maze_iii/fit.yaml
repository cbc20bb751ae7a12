# Maze III's fits (Maze II's training levels) (appendix A: 50 epochs; optimizer and schedule are the methods' settings) with
# rollout evaluation on the train and test envs every 10 epochs and at the end, on the stores of
# data.yaml; a method (configs/methods/) composes over it:
#   arp fit --config configs/tasks/maze_iii/fit.yaml --config configs/methods/arp_dt.yaml
seed_everything: 0
trainer:
  accelerator: cpu
  devices: 1
  max_epochs: 50
  gradient_clip_val: 1.0
  log_every_n_steps: 20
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
    train: data/maze_iii/train.h5          # data.yaml's out_dir (arp experiment: its own stores)
    val: data/maze_iii/val.h5
    num_workers: 2
