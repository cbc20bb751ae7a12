# TensorBoard run folders: <save_dir>/<name>/version_<n> (events, checkpoints, config).
class_path: lightning.pytorch.loggers.TensorBoardLogger
init_args:
  save_dir: runs
  name: tensorboard
  default_hp_metric: false
