# @package _global_
# The full model with the paper's K-means contacts: the refinement balances the pair's two points,
# the output is the K-means clusters (not the balanced hand-sized sets of the default).
variant: kmeans_contacts
inference:
  contacts:
    method: kmeans
