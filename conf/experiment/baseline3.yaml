# @package _global_
# Baseline3: both branches, trained without L_a2.
variant: baseline3
train:
  bspn:
    use_la2: false
