"""Small HTML building blocks for the offline report: escaping, tables, the page shell.

Every page links the one stylesheet beside it and carries a short inline script that, once the
page has loaded, counts the images that failed to load into ``body[data-broken-images]`` and
shows a warning listing them (a report folder copied only in part says so at once).
"""

from __future__ import annotations

import html
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class Raw:
    """Markup that is inserted as it is (already escaped)."""

    markup: str


Cell = str | int | float | Raw | None


def text(value: Cell) -> str:
    """Escaped HTML of a cell value: floats with 3 decimals, None as an en dash."""
    if isinstance(value, Raw):
        return value.markup
    if value is None:
        return "–"
    if isinstance(value, float):
        return f"{value:.3f}"
    return html.escape(str(value))


def link(href: str, label: Cell) -> Raw:
    return Raw(f'<a href="{html.escape(href, quote=True)}">{text(label)}</a>')


def image(src: str, alt: str, css_class: str = "") -> Raw:
    cls = f' class="{css_class}"' if css_class else ""
    return Raw(f'<img src="{html.escape(src, quote=True)}" alt="{html.escape(alt)}"{cls}>')


def table(header: Sequence[str], rows: Iterable[Sequence[Cell]], css_class: str = "") -> str:
    cls = f' class="{css_class}"' if css_class else ""
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "\n".join("<tr>" + "".join(f"<td>{text(c)}</td>" for c in row) + "</tr>" for row in rows)
    return f"<table{cls}>\n<thead><tr>{head}</tr></thead>\n<tbody>\n{body}\n</tbody></table>"


def markdown_to_html(markdown: str) -> str:
    """The subset of Markdown the evaluation's tables use: ``###`` headings, pipe tables
    (header, ``|---|`` rule, rows), inline ``code``; other lines become paragraphs."""
    blocks, rows = [], []

    def flush():
        if rows:
            blocks.append(table(rows[0], rows[2:], "metrics") if len(rows) > 1 else "")
            rows.clear()

    for line in markdown.splitlines():
        stripped = line.strip()
        if stripped.startswith("|"):
            cells = [c.strip() for c in stripped.strip("|").split("|")]
            rows.append(cells)
            continue
        flush()
        if stripped.startswith("### "):
            blocks.append(f"<h3>{_inline(stripped[4:])}</h3>")
        elif stripped:
            blocks.append(f"<p>{_inline(stripped)}</p>")
    flush()
    return "\n".join(blocks)


def _inline(value: str) -> str:
    return re.sub(r"`([^`]*)`", r"<code>\1</code>", html.escape(value))


_LOAD_CHECK = """<script>
window.addEventListener("load", function () {
  var broken = Array.prototype.filter.call(document.images, function (img) {
    return !(img.complete && img.naturalWidth > 0);
  });
  document.body.setAttribute("data-broken-images", String(broken.length));
  if (broken.length) {
    var note = document.createElement("p");
    note.className = "warning";
    note.textContent = broken.length + " image(s) failed to load: " +
      broken.map(function (img) { return img.getAttribute("src"); }).join(", ");
    document.body.insertBefore(note, document.body.firstChild);
  }
});
</script>"""


def page(title: str, body: str, stylesheet: str, nav: Sequence[Raw] = ()) -> str:
    """A complete HTML document; ``stylesheet`` the relative href of ``report.css``."""
    navigation = " · ".join(n.markup for n in nav)
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>{html.escape(title)}</title>
<link rel="stylesheet" href="{html.escape(stylesheet, quote=True)}">
</head>
<body>
<nav>{navigation}</nav>
<h1>{html.escape(title)}</h1>
{body}
{_LOAD_CHECK}
</body>
</html>
"""


#: the text of report.css, the stylesheet every page links (its name: layout.STYLESHEET)
REPORT_CSS = """body { font: 14px/1.4 system-ui, sans-serif; margin: 1.5em; color: #222; }
nav { margin-bottom: 1em; } nav a { margin-right: .3em; }
h1 { font-size: 1.5em; } h2 { margin-top: 1.6em; border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; margin: .5em 0 1em; font-size: 13px; }
th, td { border: 1px solid #ccc; padding: 2px 6px; text-align: right; }
th { background: #f0f0f0; } td:first-child, th:first-child { text-align: left; }
img.view { max-width: 100%; border: 1px solid #999; }
img.view-bev { height: 640px; } img.view-scene3d { width: 640px; }
.views { display: flex; flex-wrap: wrap; gap: 8px; align-items: flex-start; }
.tables { display: flex; flex-wrap: wrap; gap: 24px; align-items: flex-start; }
.gallery { display: flex; flex-wrap: wrap; gap: 10px; }
.card { border: 1px solid #bbb; border-radius: 4px; padding: 6px; width: 740px; }
.card img { width: 240px; height: 150px; margin-right: 2px; border: 1px solid #999; }
.card .missing { display: inline-block; width: 240px; height: 150px; background: #eee;
  color: #777; text-align: center; line-height: 150px; vertical-align: top; }
.kind { display: inline-block; padding: 0 6px; border-radius: 3px; color: #fff;
  background: #555; margin-right: 6px; }
.kind-missed { background: #c0392b; } .kind-false-positive { background: #d35400; }
.kind-class-confusion { background: #8e44ad; } .kind-low-iou { background: #b7950b; }
.kind-rescued { background: #2471a3; } .kind-overridden { background: #117864; }
.kind-flicker { background: #a93226; } .kind-track-confirmed { background: #9a7d0a; }
.swatch { display: inline-block; width: 1em; height: 1em; vertical-align: middle;
  border: 1px solid #666; margin-right: 3px; }
.warning { background: #fdd; border: 1px solid #c00; padding: .5em; }
.plots img { max-width: 100%; }
"""
