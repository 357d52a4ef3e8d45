# Training of the four networks (paper Sec. 3.2-3.3, 4.1). Loss weights are the paper's.
sspn:
  k: 32                  # patch size (nearest neighbours)
  epochs: 30
  points_per_object: 1000
  batch_size: 256
  lr: 0.001
  seed: ${seed}
correction:
  canonical_yaw: true
  epochs: 100
  batch_size: 4
  n_points: 2048
  lr: 0.001
  seed: ${seed}
bspn:
  epochs: 3000
  lr: 0.001
  batch_size: 8
  n_points: 5000
  w1: 1.0
  w2: 1.0
  w3: 2.0
  lambda1: 0.5          # the paper's 1.0 is for its 1/N mean; with la1_norm=partnered 0.5 measured best (docs/readings.md)
  lambda2: 1.5
  K: 2000                # iteration starts at epoch K (mug, tool; pot, pan: 1500)
  M: 200                 # every M epochs (mug, tool; pot, pan: 250)
  m: 5                   # at most m updates S^t = B^(t-1)
  sigma_s: 0.8
  sigma_p: 0.12
  gt_per_point: 1000
  seed: ${seed}
  balance_temperature: 0.2  # soft argmax of L_p (Eq. 7); 0.05 flattened the right-hand region
  la1_mode: lift         # Eq. 4 reading: lift (only the lower member of a pair moves) | symmetric
  la1_norm: partnered    # Eq. 4's mean: partnered (per object, over its paired points) | points (1/N, as printed)
  canonical_yaw: true    # networks see the object turned so its saliency points along +x
  # ablation switches (conf/experiment/ sets them)
  variant_vectors_only: false
  gt_vectors: both
  use_la2: true
  la2_psi: true
  iterative: true
  use_lp: true
bcpn:
  epochs: 300
  lr: 0.001
  batch_size: 8
  n_points: 5000
  w4: 1.5
  tau: 0.5
  class_weighting: balanced
  canonical_yaw: true
  seed: ${seed}
