"""Batch reports: summary.csv (deterministic), timings.csv and summary.md (wall clock), JUnit XML.

summary.csv holds only what the same inputs and seeds reproduce exactly, so it can be compared byte for
byte; every wall-clock figure (job time, `pipeline_time_s`, `wall_time_s`, `realtime_factor`) goes to
timings.csv and summary.md instead.
"""

from __future__ import annotations

import csv
import io
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any, NamedTuple

from ..workflows.provenance import PROVENANCE_KEYS
from .records import Entry, Outcome

TIMING_KEYS = ("pipeline_time_s", "wall_time_s", "realtime_factor")
# Constant per batch, lists, or already in their own column.
SKIP_KEYS = frozenset({"task", "command", "ok", "failures", "throws", "out_dir", "limits", "infeasible",
                       "infeasible_category", "infeasible_message", "figure", *TIMING_KEYS,
                       *PROVENANCE_KEYS})  # provenance varies from run to run: summary.json only
STATUSES = ("passed", "failed", "error")


class Record(NamedTuple):
    """One finished batch row."""

    entry: Entry
    outcome: Outcome


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)  # shortest round-trip form: stable and exact
    return str(value)


def _ordered_keys(rows: list[dict[str, Any]], skip: frozenset[str] = frozenset()) -> list[str]:
    keys: dict[str, None] = {}
    for row in rows:
        for key, value in row.items():
            if key not in skip and not isinstance(value, (list, dict)):
                keys.setdefault(key, None)
    return list(keys)


def counts(records: list[Record]) -> dict[str, int]:
    """How many rows passed, failed and errored."""
    return {s: sum(r.outcome.status == s for r in records) for s in STATUSES}


def summary_csv_text(records: list[Record]) -> str:
    """summary.csv: identity, swept values, status, category (why it did not pass) and message, then every
    scalar summary figure."""
    value_cols = _ordered_keys([r.entry.values for r in records])
    metric_cols = _ordered_keys([r.outcome.summary or {} for r in records], SKIP_KEYS)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(["run", "task", "file", "variant", *value_cols, "status", "category", "message", *metric_cols])
    for r in records:
        summary = r.outcome.summary or {}
        writer.writerow([
            r.entry.run, r.entry.task, r.entry.file, _cell(r.entry.variant),
            *(_cell(r.entry.values.get(k)) for k in value_cols),
            r.outcome.status, r.outcome.category, r.outcome.message,
            *(_cell(summary.get(k)) for k in metric_cols),
        ])
    return buf.getvalue()


def timings_csv_text(records: list[Record]) -> str:
    """timings.csv: the wall-clock figures kept out of summary.csv."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(["run", "status", "job_wall_s", *TIMING_KEYS])
    for r in records:
        summary = r.outcome.summary or {}
        writer.writerow([r.entry.run, r.outcome.status, f"{r.outcome.wall_s:.3f}",
                         *(_cell(summary.get(k)) for k in TIMING_KEYS)])
    return buf.getvalue()


def _md_escape(text: str) -> str:
    return text.replace("|", "\\|")


def _fmt(value: Any) -> str:
    return f"{value:.3g}" if isinstance(value, float) else _cell(value)


def summary_md_text(records: list[Record], command: str, where: str, wall_s: float,
                    figures: list[str] | None = None) -> str:
    """summary.md: counts, throughput and one table row per task (swept values, errors, wall-clock time)."""
    c = counts(records)
    rate = len(records) / wall_s * 60.0 if wall_s > 0 else 0.0
    value_cols = _ordered_keys([r.entry.values for r in records])
    head = ["run", *value_cols, "status", "category", "tip error max [m]", "RCM error max [m]", "job wall [s]",
            "message"]
    lines = [
        f"# suture batch: {command}",
        "",
        f"{len(records)} tasks: {c['passed']} passed, {c['failed']} failed, {c['error']} error.",
        f"Wall time {wall_s:.1f} s on {where} ({rate:.1f} tasks/min).",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    for r in records:
        s = r.outcome.summary or {}
        cells = [_md_escape(r.entry.run), *(_fmt(r.entry.values.get(k)) for k in value_cols), r.outcome.status,
                 r.outcome.category, _fmt(s.get("tip_error_max_m")), _fmt(s.get("rcm_error_max_m")), f"{r.outcome.wall_s:.2f}",
                 _md_escape(r.outcome.message)]
        lines.append("| " + " | ".join(cells) + " |")
    for fig in figures or []:
        lines += ["", fig if fig.startswith("(") else f"![sweep]({fig})"]  # "(...)": a figure that was not drawn
    return "\n".join(lines) + "\n"


def junit_xml(records: list[Record], command: str) -> ET.ElementTree:
    """JUnit XML: one testcase per row; <failure> infeasible or outside limits (type: the category), <error>
    invalid or crashed."""
    c = counts(records)
    total_s = f"{sum(r.outcome.wall_s for r in records):.3f}"
    attrs = {"tests": str(len(records)), "failures": str(c["failed"]), "errors": str(c["error"]), "time": total_s}
    root = ET.Element("testsuites", {"name": "suture batch", **attrs})
    suite = ET.SubElement(root, "testsuite", {"name": f"suture batch {command}", "skipped": "0", **attrs})
    for r in records:
        case = ET.SubElement(suite, "testcase", {
            "classname": f"suture.{command}.{r.entry.task}", "name": r.entry.run,
            "file": r.entry.file, "time": f"{r.outcome.wall_s:.3f}",
        })
        if r.outcome.status in ("failed", "error"):
            tag = "failure" if r.outcome.status == "failed" else "error"
            node = ET.SubElement(case, tag, {"message": r.outcome.message, "type": r.outcome.category or tag})
            node.text = f"[{r.outcome.category}] {r.outcome.message}" if r.outcome.category else r.outcome.message
    tree = ET.ElementTree(root)
    ET.indent(tree)
    return tree


def write_junit(path: Path, records: list[Record], command: str) -> None:
    """Write the JUnit XML file (UTF-8, with declaration)."""
    from ..files.atomic import atomic_path

    with atomic_path(path) as tmp:
        junit_xml(records, command).write(tmp, encoding="utf-8", xml_declaration=True)
