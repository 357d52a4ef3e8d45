"""Generic labelled bar chart (grasp coverage per category, success rates, ...)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from bigrasp.viz._figure import new_figure, save


def save_bar_chart(table, path, title: str = "", ylabel: str = "", value_format: str = "{:.2f}") -> Path:
    """Bars for a ``{name: value}`` dict or pandas Series, each bar annotated with its value."""
    items = list(table.items())
    if not items:
        raise ValueError("save_bar_chart got an empty table")
    names = [str(k) for k, _ in items]
    values = np.array([float(v) for _, v in items])
    fig = new_figure(max(4.0, 0.9 * len(names) + 1.5), 4.0)
    ax = fig.add_subplot(1, 1, 1)
    bars = ax.bar(names, values, color="#4c78a8", edgecolor="black", linewidth=0.6)
    for bar, v in zip(bars, values):
        ax.annotate(value_format.format(v), (bar.get_x() + bar.get_width() / 2, v), ha="center",
                    va="bottom" if v >= 0 else "top", fontsize=8, xytext=(0, 2 if v >= 0 else -2),
                    textcoords="offset points")
    top = max(float(values.max()), 0.0)
    ax.set_ylim(min(float(values.min()), 0.0) * 1.15, top * 1.15 if top > 0 else 1.0)
    ax.set_title(title, fontsize=12)
    ax.set_ylabel(ylabel)
    ax.tick_params(axis="x", rotation=30 if len(names) > 4 else 0)
    ax.spines[["top", "right"]].set_visible(False)
    fig.tight_layout()
    return save(fig, path)


GROUP_COLORS = ("#9e9e9e", "#4c78a8", "#f58518", "#54a24b", "#e45756", "#72b7b2", "#b279a2", "#eeca3b")


def draw_grouped_bars(ax, table, ylabel: str = "", value_format: str = "{:.2f}") -> None:
    """Grouped bars on ``ax``: the table's columns on x, one coloured bar per row (method), NaN left out."""
    values = np.asarray(table.to_numpy(dtype=float))  # (n_groups, n_columns)
    if values.size == 0:
        raise ValueError("draw_grouped_bars got an empty table")
    n_rows, n_cols = values.shape
    width = 0.8 / n_rows
    x = np.arange(n_cols)
    for i, (name, row) in enumerate(zip(table.index, values)):
        bars = ax.bar(x + (i - (n_rows - 1) / 2) * width, np.nan_to_num(row), width, label=str(name),
                      color=GROUP_COLORS[i % len(GROUP_COLORS)], edgecolor="black", linewidth=0.5)
        if n_rows * n_cols <= 40:
            for bar, v in zip(bars, row):
                if np.isfinite(v):
                    ax.annotate(value_format.format(v), (bar.get_x() + bar.get_width() / 2, v), ha="center",
                                va="bottom", fontsize=6, xytext=(0, 1), textcoords="offset points")
    finite = values[np.isfinite(values)]
    top = float(finite.max()) if finite.size else 1.0
    ax.set_ylim(min(float(finite.min()) if finite.size else 0.0, 0.0) * 1.15, max(top, 1e-9) * 1.18)
    tilt = n_cols > 4
    ax.set_xticks(x, [str(c) for c in table.columns], rotation=30 if tilt else 0, ha="right" if tilt else "center")
    ax.set_ylabel(ylabel)
    ax.legend(fontsize=8, frameon=False, ncol=min(n_rows, 4))
    ax.spines[["top", "right"]].set_visible(False)


def save_grouped_bar_chart(table, path, title: str = "", ylabel: str = "", value_format: str = "{:.2f}") -> Path:
    """Grouped bar chart of a DataFrame: columns (e.g. categories) on x, one bar per row (e.g. method).

    For Table 1 pass ``success_table(...)``: categories and "mean" on x, one bar per method.
    """
    fig = new_figure(max(5.0, 0.45 * table.shape[0] * table.shape[1] + 2.0), 4.0)
    ax = fig.add_subplot(1, 1, 1)
    draw_grouped_bars(ax, table, ylabel=ylabel, value_format=value_format)
    ax.set_title(title, fontsize=12)
    fig.tight_layout()
    return save(fig, path)
