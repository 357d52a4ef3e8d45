"""The pipeline's markdown report: ``report.md`` (summary, tables, picture links) plus ``report.png``."""
from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from bigrasp.errors import InputError
from bigrasp.reporting.tables import format_cell, to_markdown_table
from bigrasp.viz.overview import MAX_OVERVIEW_PICTURES, save_overview_picture

REPORT_MD = "report.md"
REPORT_PNG = "report.png"


def write_pipeline_report(out_dir, *, title: str, summary: dict[str, float | str], category_table: pd.DataFrame,
                          object_rows: list[dict], pictures: dict[str, list[Path]],
                          sections: Sequence[tuple[str, str]] = (), fmt: str = "{:.3f}",
                          chart_columns: Sequence[str] | None = None) -> Path:
    """Write ``out_dir/report.md`` and its one-page overview ``out_dir/report.png``; return the .md path.

    ``category_table`` has one row per category (index) and metric columns; ``object_rows`` one dict
    per object (columns = union of keys, in first-seen order); ``pictures`` maps an object (or any
    caption) to PNG files, linked relative to ``out_dir``. ``chart_columns`` are the columns the
    overview charts (default: every numeric one). ``sections`` are extra ``(heading, markdown
    body)`` pairs appended verbatim, so later stages (grasp, simulation) can add their own results.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    _check_pictures(pictures)
    save_overview_picture(category_table, _overview_pictures(pictures), out_dir / REPORT_PNG, title=title,
                          chart_columns=None if chart_columns is None else list(chart_columns))
    parts = [f"# {title}\n", f"![overview]({REPORT_PNG})\n", "## Run summary\n", _summary_list(summary, fmt),
             "## Metrics per category\n", _table_or_note(category_table, fmt),
             "## Objects\n", _table_or_note(pd.DataFrame(object_rows), fmt, index=False),
             "## Pictures\n", _picture_links(pictures, out_dir)]
    for heading, body in sections:
        parts += [f"## {heading}\n", body.rstrip("\n") + "\n"]
    path = out_dir / REPORT_MD
    path.write_text("\n".join(parts), encoding="utf-8")
    return path


def _check_pictures(pictures: dict[str, list[Path]]) -> None:
    for paths in pictures.values():
        for p in paths:
            if not Path(p).is_file():
                raise InputError(p, "picture not found")


def _overview_pictures(pictures: dict[str, list[Path]]) -> list[tuple[str, Path]]:
    """Up to 8 pictures, round-robin over the objects so each object shows before any shows twice."""
    chosen: list[tuple[str, Path]] = []
    depth = max((len(v) for v in pictures.values()), default=0)
    for level in range(depth):
        for name, paths in pictures.items():
            if level < len(paths) and len(chosen) < MAX_OVERVIEW_PICTURES:
                chosen.append((name, Path(paths[level])))
    return chosen


def _summary_list(summary: dict[str, float | str], fmt: str) -> str:
    if not summary:
        return "_No summary values._\n"
    return "".join(f"- **{format_cell(k)}**: {format_cell(v, fmt)}\n" for k, v in summary.items())


def _table_or_note(df: pd.DataFrame, fmt: str, index: bool = True) -> str:
    return to_markdown_table(df, fmt, index=index) if len(df.columns) and len(df) else "_Empty._\n"


def _picture_links(pictures: dict[str, list[Path]], out_dir: Path) -> str:
    if not pictures:
        return "_No pictures._\n"
    lines = []
    for name, paths in pictures.items():
        links = " ".join(f"![{name} {i + 1}]({_relative_link(p, out_dir)})" for i, p in enumerate(paths))
        lines.append(f"### {name}\n\n{links}\n")
    return "\n".join(lines)


def _relative_link(path, out_dir: Path) -> str:
    """A forward-slash path from the report folder to ``path``, with spaces escaped for markdown."""
    rel = os.path.relpath(Path(path).resolve(), out_dir.resolve())
    return Path(rel).as_posix().replace(" ", "%20")
