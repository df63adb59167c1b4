"""view.html: one self-contained page (three.js and the viewer inlined, the data embedded; no network), that
works from file://.

The joint log travels whole as little-endian float64 (base64): `joints()` returns the CSV's numbers exactly.
"""

from __future__ import annotations

import base64
import html
import json
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent


def _f64(values: Any) -> str:
    return base64.b64encode(np.ascontiguousarray(values, dtype="<f8").tobytes()).decode("ascii")


def _json_parts(data: dict[str, Any]) -> Iterator[str]:
    """The page's JSON blob in pieces, the bytes of `json.dumps(data, separators=(",", ":"))` with `</` escaped.

    t and q (arrays) go out as base64 one column at a time: a long log's blob is tens of MB, and never exists
    whole. The other values are small; a piece never ends inside `</` (the encoder yields strings whole).
    """
    encoder = json.JSONEncoder(separators=(",", ":"), allow_nan=False)
    yield "{"
    for i, (key, value) in enumerate(data.items()):
        yield ("," if i else "") + encoder.encode(key) + ":"
        if key == "t":
            yield f'"{_f64(value)}"'
        elif key == "q":
            yield "["
            for j, col in enumerate(value):
                yield ("," if j else "") + f'"{_f64(col)}"'
            yield "]"
        else:
            yield from (piece.replace("</", "<\\/") for piece in encoder.iterencode(value))
    yield "}"


def page_parts(data: dict[str, Any]) -> Iterator[str]:
    """The page's HTML text for replay data (scene_data.replay_data), in pieces to write one after another."""
    three = (HERE / "three.min.js").read_text(encoding="utf-8")
    viewer = (HERE / "viewer.js").read_text(encoding="utf-8")
    style = (HERE / "viewer.css").read_text(encoding="utf-8")
    title = html.escape(data["title"])
    yield (f"<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{title}</title>\n"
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
           "<script id=\"suture-data\" type=\"application/json\">")
    yield from _json_parts(data)
    yield f"</script>\n<script>{viewer}</script>\n</body></html>\n"


def render_page(data: dict[str, Any]) -> str:
    """The page's HTML text for replay data, whole."""
    return "".join(page_parts(data))


def write_page(data: dict[str, Any], path: Path) -> tuple[Path, float]:
    """Write view.html piece by piece to a temporary name, then rename it (`atomic_path`: a reader never sees half
    a page, and the page never exists as one string in memory); returns the path and the seconds it took."""
    from ..files.atomic import atomic_path

    start = time.perf_counter()
    with atomic_path(path) as tmp, tmp.open("w", encoding="utf-8") as fh:
        for part in page_parts(data):
            fh.write(part)
    return path, time.perf_counter() - start
