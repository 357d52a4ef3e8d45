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
    epochs: 150        # 300 with the 3-per-category training split; 48 objects give twice the steps per epoch
    lr: 0.003
    batch_size: 8
    n_points: 512
    encoder_widths: [64, 128, 128, 256, 512]
    decoder_widths: [256, 128, 64]
  bspn:
    epochs: 200
    lr: 0.003
    n_points: 512
    K: 100
    M: 25
    m: 3
    enc_widths: [64, 128, 128, 256, 512]
    dec_widths: [256, 128, 64]
  bcpn:
    epochs: 30
    lr: 0.003
    n_points: 512
    enc_widths: [64, 128, 128, 256, 512]
    dec_widths: [256, 128, 64]
inference:
  refine:
    max_iters: 200
grasp:
  objects_per_category: 2     # Table 1 over 16 objects per method (~1.5 min more than 1)
