"""One self-contained HTML report: inline CSS, tables from ``DataFrame.to_html``, images as base64
data URIs. No scripts and no external resources, so it opens offline and from an e-mail attachment."""
from __future__ import annotations

import base64
import html
from pathlib import Path

import pandas as pd

from bigrasp.errors import InputError
from bigrasp.reporting.tables import NA_TEXT

IMAGE_TYPES = {".png": "image/png", ".jpg": "image/jpeg", ".jpeg": "image/jpeg", ".gif": "image/gif",
               ".svg": "image/svg+xml", ".webp": "image/webp"}
Gallery = list[tuple[str, Path]] | dict[str, list[Path]]

CSS = """
body { font-family: "DejaVu Sans", Helvetica, Arial, sans-serif; margin: 2em auto; max-width: 1100px;
       color: #222; background: #fff; line-height: 1.4; }
h1 { border-bottom: 2px solid #4c78a8; padding-bottom: .2em; }
h2 { margin-top: 1.6em; color: #2b4c70; }
table.report { border-collapse: collapse; margin: .5em 0 1em; font-size: .9em; }
table.report th, table.report td { border: 1px solid #c8cfd8; padding: .3em .7em; text-align: right; }
table.report th { background: #e8eef5; }
table.report tbody tr:nth-child(even) { background: #f6f8fa; }
figure { display: inline-block; margin: .4em; text-align: center; vertical-align: top; }
figure img { max-width: 100%; border: 1px solid #ddd; }
figure.chart img { max-width: 1000px; }
figure.thumb img { width: 250px; }
figcaption { font-size: .85em; color: #555; }
p.notes { white-space: pre-wrap; }
"""


def write_html_report(path, *, title: str, tables: dict[str, pd.DataFrame], charts: dict[str, Path],
                      gallery: Gallery, notes: str = "", float_format: str = "{:.3f}") -> Path:
    """Write one self-contained HTML file (every image embedded, no JavaScript) and return its path.

    ``tables`` and ``charts`` map a heading to a DataFrame / an image file. ``gallery`` is a list of
    ``(caption, image)`` or a dict ``{group heading: [images]}``. ``notes`` is plain text (escaped,
    line breaks kept). All text is HTML-escaped, so names from user files cannot inject markup.
    """
    body = [f"<h1>{html.escape(title)}</h1>"]
    if notes:
        body.append(f'<p class="notes">{html.escape(notes)}</p>')
    for heading, df in tables.items():
        body += [f"<h2>{html.escape(heading)}</h2>", _table_html(df, float_format)]
    if charts:
        body.append("<h2>Charts</h2>")
        body += [_figure_html(caption, image, "chart") for caption, image in charts.items()]
    body += _gallery_html(gallery)
    page = ("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
            f"<title>{html.escape(title)}</title>\n<style>{CSS}</style>\n</head>\n<body>\n"
            + "\n".join(body) + "\n</body>\n</html>\n")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(page, encoding="utf-8")
    return path


def _table_html(df: pd.DataFrame, float_format: str) -> str:
    if df.index.name is not None and df.columns.name is None:
        df = df.rename_axis(index=None, columns=df.index.name)  # index label in the corner, one header row
    return df.to_html(classes="report", border=0, na_rep=NA_TEXT, escape=True,
                      float_format=lambda v: float_format.format(v))


def _gallery_html(gallery: Gallery) -> list[str]:
    if not gallery:
        return []
    out = ["<h2>Gallery</h2>"]
    if isinstance(gallery, dict):
        for group, images in gallery.items():
            out.append(f"<h3>{html.escape(str(group))}</h3>")
            out += [_figure_html(f"{group} {i + 1}", image, "thumb") for i, image in enumerate(images)]
    else:
        out += [_figure_html(caption, image, "thumb") for caption, image in gallery]
    return out


def _figure_html(caption: str, image, kind: str) -> str:
    text = html.escape(str(caption))
    return (f'<figure class="{kind}"><img src="{image_data_uri(image)}" alt="{text}">'
            f"<figcaption>{text}</figcaption></figure>")


def image_data_uri(path) -> str:
    """``data:<mime>;base64,...`` for an image file; the type comes from the file suffix."""
    path = Path(path)
    mime = IMAGE_TYPES.get(path.suffix.lower())
    if mime is None:
        raise InputError(path, f"unsupported image type {path.suffix!r}; expected one of {sorted(IMAGE_TYPES)}")
    if not path.is_file():
        raise InputError(path, "image not found")
    return f"data:{mime};base64,{base64.b64encode(path.read_bytes()).decode('ascii')}"
