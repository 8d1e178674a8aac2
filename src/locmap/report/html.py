"""A self-contained HTML report: text, tables and figures inlined as base64 PNG (also saved beside it).

Figures are matplotlib ``Figure`` objects saved with ``Figure.savefig`` (matplotlib picks its Agg canvas for
PNG itself), so writing a report neither uses pyplot nor switches the user's backend; this module does not
import matplotlib at all.
"""

from __future__ import annotations

import base64
import html
import io
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["Section", "write_report"]

_STYLE = """
body { font-family: system-ui, sans-serif; max-width: 980px; margin: 2em auto; padding: 0 1em; color: #222;
       overflow-wrap: anywhere; }
h1 { font-size: 1.6em; } h2 { font-size: 1.25em; margin-top: 2em; border-bottom: 1px solid #ddd; }
table { border-collapse: collapse; margin: 1em 0; display: block; max-width: 100%; overflow-x: auto; }
td, th { padding: 0.25em 0.8em; border-bottom: 1px solid #eee; }
th { text-align: left; } td.num { text-align: right; font-variant-numeric: tabular-nums; }
figure { margin: 1em 0; } figure img { max-width: 100%; } figcaption { color: #555; font-size: 0.9em; }
"""


@dataclass
class Section:
    """A part of a report: heading, paragraphs, tables (lists of rows, the first the header), figures."""

    heading: str
    paragraphs: list[str] = field(default_factory=list)
    tables: list[list[list[object]]] = field(default_factory=list)
    figures: list[tuple[str, Figure, str]] = field(default_factory=list)  # (file stem, figure, caption)


def write_report(folder: Path, title: str, sections: list[Section], filename: str = "report.html") -> Path:
    """Write ``folder/filename`` and one PNG per figure beside it; return the HTML path."""
    folder = Path(folder)
    body = [f"<h1>{html.escape(title)}</h1>"]
    for s in sections:
        body.append(f"<h2>{html.escape(s.heading)}</h2>")
        body += [f"<p>{html.escape(p)}</p>" for p in s.paragraphs]
        body += [_table(t) for t in s.tables]
        for stem, fig, caption in s.figures:
            png = _png(fig)
            (folder / f"{stem}.png").write_bytes(png)
            data = base64.b64encode(png).decode("ascii")
            body.append(
                f'<figure><img alt="{html.escape(caption)}" src="data:image/png;base64,{data}">'
                f"<figcaption>{html.escape(caption)}</figcaption></figure>"
            )
    page = (
        f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>'
        f"<style>{_STYLE}</style></head><body>\n" + "\n".join(body) + "\n</body></html>\n"
    )
    path = folder / filename
    path.write_text(page, encoding="utf-8")
    return path


def _png(fig: Figure) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    fig.clear()
    return buf.getvalue()


def _table(rows: list[list[object]]) -> str:
    def cell(v, tag):
        if isinstance(v, float):
            return f'<{tag} class="num">{v:.4g}</{tag}>'
        if isinstance(v, int) and not isinstance(v, bool):
            return f'<{tag} class="num">{v}</{tag}>'
        return f"<{tag}>{html.escape(str(v))}</{tag}>"

    head = "<tr>" + "".join(cell(v, "th") for v in rows[0]) + "</tr>"
    rest = "".join("<tr>" + "".join(cell(v, "td") for v in r) + "</tr>" for r in rows[1:])
    return f"<table>{head}{rest}</table>"
