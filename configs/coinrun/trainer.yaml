# CoinRun training (appendix A: 50 epochs; optimizer and schedule are model settings) with
# rollout evaluation on the train and test envs every 10 epochs and at the end.
accelerator: cpu
devices: 1
max_epochs: 50
gradient_clip_val: 1.0
log_every_n_steps: 20
logger: ../logger/tensorboard.yaml
callbacks:
  # the final model, plus last.ckpt after every epoch: `--ckpt_path last` resumes a stopped fit
  # in the same run folder and TensorBoard version
  - class_path: lightning.pytorch.callbacks.ModelCheckpoint
    init_args:
      save_last: true
  - evaluation.yaml
