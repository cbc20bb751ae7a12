# The RSSM's frames through the conv encoder with 16 spatial-softmax keypoints (Levine et al.
# 2016) and trained on randomly shifted frames (up to 8 pixels along each axis, DrQ's
# pad-and-crop, beside the colour jitter): an overlay on configs/methods/rssm.yaml,
# arp_rssm.yaml and arp_rssm_plus.yaml alike. Chosen on the dev split (data_dev.yaml: demos with
# the cup in the robot's 60% of the table, scored on the 20% beyond, inside the training
# region), where it is the one design whose first move reaches a part of the table no
# demonstration shows: teacher-forced, 0.9 / 1.3 cm off there and 94% within a grasp's
# tolerance, against 19.7 / 12.8 cm (the mean move) for the conv encoder, 16.0 / 2.3 with the
# keypoints alone and 13.1 / 4.9 with the shifts alone (bench/RESULTS.md, "A dev split").
#   arp fit --config configs/tasks/pickup_cup/fit.yaml --config configs/methods/rssm.yaml \
#     --config configs/tasks/pickup_cup/keypoints_encoder.yaml
model:
  init_args:
    vision:
      keypoints: 16
      mvmae_checkpoint: null  # the conv encoder's keypoints
data:
  init_args:
    augment: {brightness: 0.3, contrast: 0.3, saturation: 0.3, hue: 0.05, degrees: 0.0, shift: 8}
