# The multi-view masked autoencoder of MV-MWM (Seo et al. 2023, section 3.1) on the Pick Up
# Cup demonstrations' front and wrist cameras (ARP, appendix D: the representation under the
# world models of RSSM, ARP-RSSM and ARP-RSSM+ alike; arp_lightning/models/mvmae.py):
#   arp collect --config configs/tasks/pickup_cup/data_recovery.yaml
#   arp fit --config configs/tasks/pickup_cup/mvmae.yaml
#   arp fit --config configs/tasks/pickup_cup/fit.yaml --config configs/methods/rssm.yaml \
#     --config configs/tasks/pickup_cup/mvmae_encoder.yaml   (and arp_rssm*.yaml)
# Per step, one camera of each sample is masked whole and 75% of the other's patches, and
# the ViT reconstructs the hidden patches: each view predicted from the other. TensorBoard
# (runs/pickup_cup/mvmae) shows the masked inputs beside the reconstructions; val/loss,
# val/front_from_others, val/wrist_from_others and val/masked_patches are the losses.
# Sized for a 2-core CPU: 64x64 frames in 8x8 patches, a 4-block encoder of width 128 and a
# 2-block decoder of width 64 (0.95M parameters); MV-MWM's is a ViT with a conv stem on
# video clips of several cameras. 1.3 steps per CPU second on one thread (2,000 steps: about
# 26 CPU minutes); a 600-step pilot at this lr on 100 demos beat the mean-frame predictor
# on the hidden patches except the front view's predicted from the wrist alone, where it
# matched it (bench/RESULTS.md, "Issue 23", "The multi-view masked autoencoder").
seed_everything: 0
trainer:
  accelerator: cpu
  devices: 1
  max_steps: 2000
  val_check_interval: 200
  check_val_every_n_epoch: null
  log_every_n_steps: 10
  default_root_dir: runs/pickup_cup/mvmae
  logger:
    class_path: lightning.pytorch.loggers.TensorBoardLogger
    init_args:
      save_dir: runs/pickup_cup
      name: mvmae
      default_hp_metric: false
  callbacks:
    # last.ckpt, the autoencoder the RSSM configs load (mvmae_encoder.yaml), every 200
    # steps: `--ckpt_path last` resumes a stopped fit
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint
      init_args:
        dirpath: runs/pickup_cup/mvmae/checkpoints
        every_n_train_steps: 200
        save_last: true
        save_top_k: 0
model:
  class_path: arp_lightning.models.mvmae_pretrain.MVMAEPretraining
  init_args:
    image_size: 64
    patch_size: 8             # 64 patches per view
    dim: 128
    depth: 4
    heads: 4
    decoder_dim: 64
    decoder_depth: 2
    decoder_heads: 4
    mask_ratio: 0.75          # of the partly visible view (MAE's ratio); the other is masked whole
    optim:
      lr: 0.002               # the pilot's (1e-3 over 300 steps learned slower)
      weight_decay: 0.05      # MAE
      warmup_steps: 50
    figures: 4
data:
  class_path: arp_lightning.data.multiview.MultiViewDataModule
  init_args:
    train: data/pickup_cup_recovery/train.h5
    val: data/pickup_cup_recovery/val.h5
    views: [front, wrist]     # view 0 is the observation's camera, as the world model reads it
    batch_size: 64
    num_workers: 0
