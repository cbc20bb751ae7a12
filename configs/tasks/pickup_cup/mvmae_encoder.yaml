# The RSSM's frames through the pretrained multi-view masked autoencoder (MV-MWM's
# representation, appendix D) instead of the conv encoder: an overlay on
# configs/methods/rssm.yaml, arp_rssm.yaml and arp_rssm_plus.yaml alike.
#   arp fit --config configs/tasks/pickup_cup/mvmae.yaml
#   arp fit --config configs/tasks/pickup_cup/fit.yaml --config configs/methods/arp_rssm.yaml \
#     --config configs/tasks/pickup_cup/mvmae_encoder.yaml
# The world model reads the front camera only: each front frame's 64 patch tokens, every
# patch visible, projected to 8 numbers each (a 512-wide embedding that keeps where each
# token is). The autoencoder is fine-tuned with the world model's loss, as MV-MWM does
# (vision.mvmae_finetune: false freezes it): frozen, its tokens did not place the cup closely
# enough for a grasp (a policy on them learnt only the mean first move, 10 / 11 cm off, even on
# clean demos, where the conv encoder's is 1.3 / 1.0 cm; a linear probe of the first move from
# them is 4.2 / 6.2 cm off, from the pixels 3.1 / 4.0: bench/RESULTS.md, "Why the training
# region collapsed"). The decoder still reconstructs o_t's pixels (appendix A). The checkpoint is read
# whenever the model is built (arp evaluate too), so it must stay where it is. A training
# step costs 1.1x the conv encoder's frozen, 1.5x fine-tuned (bench/bench_mvmae.py).
model:
  init_args:
    vision:
      mvmae_checkpoint: runs/pickup_cup/mvmae/checkpoints/last.ckpt
      mvmae_finetune: true
      mvmae_token_dim: 8
      keypoints: 0            # the conv encoder's
