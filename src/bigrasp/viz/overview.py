"""One-page overview figure for a report: metrics by category on top, a grid of object pictures below."""
from __future__ import annotations

import math
from pathlib import Path

from matplotlib.image import imread

from bigrasp.errors import InputError
from bigrasp.viz._figure import new_figure, save
from bigrasp.viz.charts import draw_grouped_bars

MAX_OVERVIEW_PICTURES = 8
GRID_COLUMNS = 4


def save_overview_picture(category_table, pictures: list[tuple[str, Path]], path, title: str = "",
                          chart_columns: list[str] | None = None) -> Path:
    """Write a PNG: a grouped bar chart of ``category_table`` (rows = categories; the metrics
    ``chart_columns``, default every numeric column; categories on x, one bar per metric) above a
    grid of up to 8 ``(caption, png)`` pictures. Callers name the columns that share one axis
    (rates in [0, 1]); counts on the same axis would flatten the rates to nothing."""
    if chart_columns is not None:
        missing = [c for c in chart_columns if c not in category_table.columns]
        if missing:
            raise InputError("chart_columns", f"not in the category table: {missing}")
        category_table = category_table[list(chart_columns)]
    numeric = category_table.select_dtypes("number")
    shown = list(pictures)[:MAX_OVERVIEW_PICTURES]
    grid_rows = math.ceil(len(shown) / GRID_COLUMNS)
    has_chart = not numeric.empty
    if not has_chart and not shown:
        raise ValueError("save_overview_picture got neither metrics nor pictures")
    fig = new_figure(12.0, 4.0 * has_chart + 3.0 * grid_rows)
    spec = fig.add_gridspec(has_chart + grid_rows, GRID_COLUMNS, height_ratios=[4.0] * has_chart + [3.0] * grid_rows)
    if has_chart:
        draw_grouped_bars(fig.add_subplot(spec[0, :]), numeric.T)
    for k, (caption, picture) in enumerate(shown):
        ax = fig.add_subplot(spec[has_chart + k // GRID_COLUMNS, k % GRID_COLUMNS])
        ax.imshow(_read_png(picture))
        ax.set_title(str(caption), fontsize=9)
        ax.set_axis_off()
    if title:
        fig.suptitle(title, fontsize=14)
    fig.tight_layout()
    return save(fig, path)


def _read_png(path):
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "picture not found")
    try:
        return imread(path, format="png")
    except (OSError, ValueError, SyntaxError) as exc:
        raise InputError(path, f"not a readable PNG ({exc})") from exc
