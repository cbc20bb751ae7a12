# The RSSM baseline on Pick Up Cup (MV-MWM-like, section 4.2): the world-model policy of
# configs/pickup_cup/arp_rssm.yaml with neither R_t in the posterior nor a return decoder.
#   arp fit --config configs/pickup_cup/rssm.yaml
#   arp evaluate --config configs/pickup_cup/evaluate.yaml --ckpt runs/tensorboard/<version>/checkpoints/last.ckpt
# It keeps data.label, as the BC baseline does: evaluation then measures (and plots) the
# online reward too, though the policy never sees it.
seed_everything: 0
trainer: trainer.yaml
model:
  class_path: arp_lightning.models.arp_rssm.ARPRSSM
  init_args:
    action_type: continuous
    action_dim: 4
    conditioning: none
    context_length: 8
    frame_stack: 1
    depth: 32
    deter: 256
    groups: 16
    classes: 16
    hidden: 256
    beta: 1.0
    kl_balance: 0.8
    free_nats: 1.0
    action_weight: 1.0
    lr: 0.0003
    weight_decay: 0.0
    warmup_steps: 100
data:
  class_path: arp_lightning.data.datamodule.TrajectoryDataModule
  init_args:
    train: data/pickup_cup/train.h5
    val: data/pickup_cup/val.h5
    label: arp
    features: null
    context_length: 8
    frame_stack: 1
    batch_size: 16
    num_workers: 2
