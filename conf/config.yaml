# bigrasp configuration root. Compose with overrides: `bigrasp run data.objects_per_category=3 seed=7`.
defaults:
  - data: default
  - crowd: default
  - bimanual: default
  - train: default
  - inference: default
  - grasp: default
  - tracking: default
  - retrain: default
  - ablate: default
  - bench: default
  - runner: serial
  - profile: quick
  - _self_

seed: 0            # every random choice descends from this
device: cpu        # where the networks train and predict: cpu | cuda | cuda:N | auto (cuda when present); bigrasp.compute_device
out_dir: outputs   # reports and pictures (relative to the project home)
