# @package _global_
# Baseline6: iterative training with L_c and L_a but without the physics-balance loss L_p.
variant: baseline6
train:
  bspn:
    use_lp: false
