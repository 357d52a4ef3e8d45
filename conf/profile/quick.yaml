# @package _global_
# Laptop size: the whole `bigrasp run` in minutes on 2 CPU cores. Same method, fewer points,
# epochs and channels; `profile=paper` restores the paper's sizes.
profile_name: quick
data:
  n_points: 2048
train:
  sspn:
    epochs: 12
    points_per_object: 600
  correction:
    epochs: 30
    n_points: 1024
    encoder_widths: [64, 128, 128, 256, 512]
    decoder_widths: [256, 128, 64]
  bspn:
    epochs: 60
    n_points: 1024
    K: 30
    M: 8
    m: 3
    enc_widths: [64, 128, 128, 256, 512]
    dec_widths: [256, 128, 64]
  bcpn:
    epochs: 40
    n_points: 1024
    enc_widths: [64, 128, 128, 256, 512]
    dec_widths: [256, 128, 64]
inference:
  refine:
    max_iters: 200
grasp:
  objects_per_category: 2
