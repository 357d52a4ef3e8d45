# @package _global_
# The paper's sizes (Sec. 4.1): 5000 points per object; K, M per category in train.
profile_name: paper
data:
  n_points: 5000
