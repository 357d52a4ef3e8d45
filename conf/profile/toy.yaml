# @package _global_
# Smoke-test size: the whole method end to end in about two minutes on 2 cores (`bigrasp run profile=toy`),
# two categories, tiny networks. The flow tests run on it; the numbers it gives mean nothing.
profile_name: toy
data:
  categories: [mug, pan]
  objects_per_category: 3
  train_per_category: 2
  val_per_category: 0
  n_points: 256
  workers: 1
crowd:
  n_workers: 8
train:
  sspn:
    epochs: 2
    points_per_object: 200
  correction:
    epochs: 2
    n_points: 256
    encoder_widths: [16, 32, 32, 32, 64]
    decoder_widths: [32, 32, 16]
  bspn:
    epochs: 6
    K: 2
    M: 2
    m: 2
    n_points: 256
    batch_size: 2
    enc_widths: [16, 32, 32, 32, 64]
    dec_widths: [32, 32, 16]
  bcpn:
    epochs: 3
    n_points: 256
    batch_size: 2
    enc_widths: [16, 32, 32, 32, 64]
    dec_widths: [32, 32, 16]
inference:
  refine:
    max_iters: 30
grasp:
  objects_per_category: 1
  methods: [single, ours, ours_checked]
  study:
    verify: {lifts: 1, max_pairings: 2, retries: 1}   # the check at its cheapest: two pairings, one lift each, one fresh round
    lift_repeats: 2
