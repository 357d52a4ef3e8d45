# @package _global_
# The paper's sizes (Sec. 4.1): 5000 points per object, PointNet widths 64-128-128-256-1024,
# iteration from epoch K=2000 every M=200 epochs (the mug/tool values; the paper uses K=1500,
# M=250 for pot and pan when a model is trained per category).
profile_name: paper
data:
  n_points: 5000
grasp:
  study:
    lift_repeats: 8      # the lift-stability measure at its full size
