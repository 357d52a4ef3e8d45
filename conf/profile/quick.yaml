# @package _global_
# Laptop size: the whole `bigrasp run` in minutes on 2 CPU cores.
profile_name: quick
data:
  n_points: 2048
