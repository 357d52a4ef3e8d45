"""bigrasp.viz: headless (Agg) pictures of part-labelled meshes, saliency maps, contacts and bar charts."""
from bigrasp.viz.charts import save_bar_chart, save_grouped_bar_chart
from bigrasp.viz.mesh_render import PART_COLORS, render_part_mesh, save_category_picture, save_gallery
from bigrasp.viz.overview import save_overview_picture
from bigrasp.viz.point_maps import save_maps_picture, save_saliency_picture

__all__ = ["PART_COLORS", "render_part_mesh", "save_bar_chart", "save_category_picture", "save_gallery",
           "save_grouped_bar_chart", "save_maps_picture", "save_overview_picture", "save_saliency_picture"]
