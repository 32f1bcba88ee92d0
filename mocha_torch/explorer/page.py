"""The explorer page: one self-contained HTML file (plotly.js, the script, the style and the data inlined)."""

from __future__ import annotations

import html
import json
from collections.abc import Callable
from pathlib import Path

from mocha_torch.explorer.data import explorer_data
from mocha_torch.explorer.pictures import add_pictures
from mocha_torch.explorer.script import SCRIPT

# Nothing may leave the page: no request of any kind, only inline scripts and styles and data: images.
POLICY = ("default-src 'none'; script-src 'unsafe-inline' 'unsafe-eval'; style-src 'unsafe-inline'; "
          "img-src data: blob:; font-src data:")
STYLE = """
body { font-family: system-ui, sans-serif; margin: 12px 18px; color: #222; }
h1 { font-size: 20px; margin: 4px 0; } h2 { font-size: 16px; margin: 18px 0 6px; }
h3 { font-size: 15px; margin: 4px 0; }
.note { color: #666; font-size: 13px; } #summary { font-size: 13px; color: #444; }
.controls { margin: 8px 0; font-size: 14px; } .controls label { margin-right: 14px; }
.top { display: flex; gap: 12px; } #front { flex: 3; height: 560px; min-width: 0; }
#detail { flex: 2; border: 1px solid #ccc; border-radius: 6px; padding: 8px 12px; font-size: 13px;
          max-height: 560px; overflow: auto; }
#slices { display: flex; gap: 6px; } #slices > div { flex: 1; height: 330px; min-width: 0; }
#parcoords { height: 380px; }
.tablebox { max-height: 340px; overflow: auto; border: 1px solid #ddd; }
table.grid, table.kv { border-collapse: collapse; font-size: 12px; }
table.grid td, table.grid th, table.kv td, table.kv th { border: 1px solid #ddd; padding: 2px 6px; text-align: right; }
table.grid tr[data-id], table.grid tr[data-gen] { cursor: pointer; }
tr.sel { background: #e3efff; } tr.dim { color: #aaa; } tr.cur { outline: 2px solid #d62728; }
img.still { display: block; margin: 8px 0; max-width: 100%; border: 1px solid #ddd; }
img.figure { max-width: 48%; margin: 6px 1% 0 0; border: 1px solid #eee; }
.curves { display: flex; gap: 6px; } .curves > div { flex: 1; height: 320px; min-width: 0; }
"""
BODY = """
<h1>{title}</h1>
<p id="summary"></p>
<div class="controls">
  <label><input type="checkbox" id="show-front"> Design Pareto set</label>
  <label><input type="checkbox" id="show-archive"> archive front (every evaluation's non-dominated points)</label>
  <label><input type="checkbox" id="show-random"> random search (its archive front)</label>
  <label><input type="checkbox" id="show-dominated" checked> dominated entries (open markers)</label>
  <button id="clear">clear selection</button> <span id="selection-count" class="note"></span>
</div>
<div class="top"><div id="front"></div>
  <div id="detail"><p class="note">Click a point or a table row: its design, trade-offs, returns, picture and
  MJCF appear here.</p></div></div>
<div id="slices"><div id="slice-0"></div><div id="slice-1"></div><div id="slice-2"></div></div>
<h2>Link scales, conditioning trade-off w~ and returns (brush an axis to select)</h2>
<div id="parcoords"></div>
<h2>The front <label class="note"><input type="checkbox" id="only-selected"> only selected rows</label></h2>
<div class="tablebox"><table class="grid"><thead id="table-head"></thead><tbody id="table-body"></tbody></table></div>
<h2>Generalist and specialists: fixed-design fronts</h2>
<div id="generalist"></div>
<h2>Training</h2>
<p id="curves-note" class="note"></p>
<div class="curves"><div id="curve-reward"></div><div id="curve-hv"></div></div>
"""


def _plotly_js() -> str:
    try:
        from plotly.offline import get_plotlyjs
    except ImportError:
        raise RuntimeError('mocha-torch explore needs plotly: pip install -e ".[explore]"') from None
    return get_plotlyjs()


def _inline(text: str) -> str:
    """Text safe inside a <script> element."""
    return text.replace("</script", "<\\/script")


def page_html(data: dict) -> str:
    """The page of `explorer_data`'s dict (pictures added or not)."""
    title = html.escape(f"{data['robot']} {data['arch']}: {data['run_dir']}")
    payload = json.dumps(data, allow_nan=False, separators=(",", ":")).replace("</", "<\\/")
    return (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
            f'<meta http-equiv="Content-Security-Policy" content="{POLICY}">'
            f"<title>{title}</title><style>{STYLE}</style>"
            f"<script>{_inline(_plotly_js())}</script></head><body>{BODY.format(title=title)}"
            f'<script type="application/json" id="explorer-data">{payload}</script>'
            f"<script>{_inline(SCRIPT)}</script></body></html>\n")


def build_page(run_dir: str | Path, pictures: bool = True, cache: dict | None = None,
               progress: Callable[[str], None] = print) -> str:
    """The explorer page of a searched run (`data.NoSearchError` if it has not been searched)."""
    _plotly_js()  # a missing plotly is said before any work
    data = explorer_data(run_dir)
    if pictures:
        add_pictures(data, cache, progress)
    else:
        data["pictures_note"] = "No pictures: the page was built with --no-pictures."
    return page_html(data)
