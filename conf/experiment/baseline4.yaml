# @package _global_
# Baseline4: L_a2 computed without psi(x).
variant: baseline4
train:
  bspn:
    la2_psi: false
