# The embedded default: parametric household objects with simulated human annotations.
name: default
source: generated
root: data
path: null
categories: [mug, pot, pan, tool, kitchen_pot, vase, kettle, cad]
train_categories: null
objects_per_category: 16   # 6 train + 10 test per category (80 test objects, as the paper's Table 1)
train_per_category: 6     # 3 gave test BCACR 0.640, 6 gave 0.714 (quick profile; docs/data.md)
val_per_category: 6       # more objects per category in the validation split (grasp.split=val: choosing weights)
stratify_styles: false  # true: training objects cover each family's styles (handle shapes, tool kinds)
n_points: 5000
units: auto
up: z
max_faces: 2000000
disturbed: false
workers: 2
