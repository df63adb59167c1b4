"""view.html: one self-contained page (three.js and the viewer inlined, the data embedded; no network), that
works from file://.

The joint log travels whole as little-endian float64 (base64): `joints()` returns the CSV's numbers exactly.
"""

from __future__ import annotations

import base64
import html
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent


def _f64(values: Any) -> str:
    return base64.b64encode(np.ascontiguousarray(values, dtype="<f8").tobytes()).decode("ascii")


def render_page(data: dict[str, Any]) -> str:
    """The page's HTML text for replay data (scene_data.replay_data)."""
    data = dict(data)
    data["t"] = _f64(data["t"])
    data["q"] = [_f64(col) for col in data["q"]]
    blob = json.dumps(data, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
    three = (HERE / "three.min.js").read_text(encoding="utf-8")
    viewer = (HERE / "viewer.js").read_text(encoding="utf-8")
    style = (HERE / "viewer.css").read_text(encoding="utf-8")
    title = html.escape(data["title"])
    return (f"<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{title}</title>\n"
            f"<style>{style}</style></head><body>\n"
            f"<div id=\"top\"><b>{title}</b> <span id=\"clock\"></span></div>\n"
            "<div id=\"scene\"></div>\n"
            "<div id=\"controls\"><button id=\"play\">play</button>"
            "<label>speed <select id=\"speed\"><option>0.25</option><option>0.5</option>"
            "<option selected>1</option><option>2</option><option>5</option><option>10</option></select></label>"
            "<div id=\"track\"><input id=\"slider\" type=\"range\" min=\"0\" max=\"1\" step=\"any\" value=\"0\">"
            "<div id=\"phases\"></div></div></div>\n"
            "<canvas id=\"plots\"></canvas>\n"
            f"<script>{three}</script>\n"
            f"<script id=\"suture-data\" type=\"application/json\">{blob}</script>\n"
            f"<script>{viewer}</script>\n</body></html>\n")


def write_page(data: dict[str, Any], path: Path) -> tuple[Path, float]:
    """Write view.html (through a temporary file, then renamed: a reader never sees half a page); returns the
    path and the seconds it took."""
    start = time.perf_counter()
    text = render_page(data)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(path)
    return path, time.perf_counter() - start
