# A user's folder of meshes: `bigrasp prepare data=meshes data.path=DIR [data.units=mm] [data.up=y]`.
defaults:
  - default
  - _self_
name: meshes
source: meshes
path: ???
