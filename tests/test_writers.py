"""files.writers.json_ready: the one JSON sanitiser writes what the three it replaced wrote (summary.json bytes)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from suturecli.files.writers import json_ready, write_summary


def _old_json_ready(d: dict[str, Any]) -> dict[str, Any]:  # files.writers before issue 18 part 4
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out[k] = _old_json_ready(v)
        elif isinstance(v, (list, tuple)):
            out[k] = [_old_json_ready(x) if isinstance(x, dict) else (x.item() if hasattr(x, "item") else x) for x in v]
        elif hasattr(v, "item"):
            out[k] = v.item()
        else:
            out[k] = v
    return out


def _old_finite_or_none(d: Any) -> Any:  # workflows.sim_job before
    if isinstance(d, dict):
        return {k: _old_finite_or_none(v) for k, v in d.items()}
    if isinstance(d, list):
        return [_old_finite_or_none(v) for v in d]
    if isinstance(d, float) and not math.isfinite(d):
        return None
    return d


def _old_plain(value: Any) -> Any:  # batch.jobs before
    return value.item() if hasattr(value, "item") else str(value)


def _leaf(rng: np.random.Generator, non_finite: bool) -> Any:
    x = float(rng.normal() * 10.0 ** rng.integers(-12, 6))
    pick = int(rng.integers(9))
    if non_finite and pick == 8:
        return [math.nan, np.float64(math.inf), -math.inf][int(rng.integers(3))]
    return [x, np.float64(x), np.float32(x), int(x * 1e3), np.int64(int(x)), bool(x > 0), np.bool_(x > 0),
            f"s{x:.3g}", None][pick]


def _tree(rng: np.random.Generator, depth: int, non_finite: bool) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for i in range(int(rng.integers(1, 6))):
        kind = int(rng.integers(4)) if depth else 0
        if kind == 1:
            out[f"d{i}"] = _tree(rng, depth - 1, non_finite)
        elif kind == 2:  # lists of numbers and of sections; NaN only in lists (the old NaN pass skipped tuples)
            out[f"l{i}"] = [_leaf(rng, non_finite) for _ in range(3)] + [_tree(rng, depth - 1, non_finite)]
        elif kind == 3:
            out[f"t{i}"] = tuple(_leaf(rng, False) for _ in range(3))
        else:
            out[f"v{i}"] = _leaf(rng, non_finite)
    return out


def _text(d: Any) -> str:
    return json.dumps(d, indent=2, allow_nan=False)


def test_plain_summaries_are_byte_identical_to_the_old_sanitiser() -> None:
    rng = np.random.default_rng(1)
    for _ in range(300):
        d = _tree(rng, 3, non_finite=False)
        assert _text(json_ready(d)) == _text(_old_json_ready(d))


def test_non_finite_figures_become_null_as_the_sim_summary_did() -> None:
    rng = np.random.default_rng(2)
    for _ in range(300):
        d = _tree(rng, 3, non_finite=True)
        assert _text(json_ready(d, null_non_finite=True)) == _text(_old_json_ready(_old_finite_or_none(d)))
    assert json_ready({"tip": [np.float64("nan"), (math.inf, 1.0)]}, null_non_finite=True) == {"tip": [None, [None, 1.0]]}
    assert json_ready({"tip": math.nan})["tip"] != json_ready({"tip": math.nan})["tip"]  # kept NaN without the flag


def test_returned_summaries_round_trip_as_the_batch_did() -> None:
    """batch.jobs: json.dumps(json_ready(x), default=str) equals the old json.dumps(x, default=item-or-str)."""
    rng = np.random.default_rng(3)
    for _ in range(300):
        d = _tree(rng, 3, non_finite=True)
        d["path"] = Path("/tmp/x")
        assert json.dumps(json_ready(d), default=str) == json.dumps(d, default=_old_plain)


def test_arrays_and_numpy_types_become_plain_python(tmp_path: Path) -> None:
    d = {"q": np.arange(3.0), "scalar": np.array(2.5), "n": np.int32(4), "nested": {"m": np.eye(2)}}
    out = json_ready(d)
    assert out == {"q": [0.0, 1.0, 2.0], "scalar": 2.5, "n": 4, "nested": {"m": [[1.0, 0.0], [0.0, 1.0]]}}
    assert type(out["n"]) is int and type(out["scalar"]) is float
    write_summary(tmp_path / "summary.json", d)
    assert json.loads((tmp_path / "summary.json").read_text()) == out
