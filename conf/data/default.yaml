# The embedded default: parametric household objects with simulated human annotations.
name: default
source: generated
root: data
path: null
categories: [mug, pot, pan, tool, kitchen_pot, vase, kettle, cad]
train_categories: null
objects_per_category: 13
train_per_category: 3
stratify_styles: false  # true: training objects cover each family's styles (handle shapes, tool kinds)
n_points: 5000
units: auto
up: z
max_faces: 2000000
disturbed: false
workers: 2
