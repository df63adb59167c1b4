"""Size and time to write of view.html and replay.mcap, for plan, sim or run folders already made, and the
largest joint difference between the page's embedded q(t), the MCAP's /joint_states and the CSV.

Run:  python benchmarks/replay.py DIR [DIR ...] [--no-mcap]
      (e.g. after `suture plan single-stitch --out /tmp/p`, `suture sim single-stitch --out /tmp/s`,
       `suture plan three-throw --out /tmp/t`)

The time to write is `write_view` (read the CSV, plan again for a sim or run folder, render, write), the
task's planning excluded where it is measured separately (`plan` in the output). The browser's joints()
after seek() is compared with the CSV by tests/test_view_browser.py (exactly equal there).
The load average is printed: on a shared machine the times only ever get worse.
"""

from __future__ import annotations

import argparse
import base64
import json
import os
import re
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main() -> None:
    from suturecli.replay.folder import find_log, folder_task, read_log
    from suturecli.replay.view import write_view

    ap = argparse.ArgumentParser()
    ap.add_argument("folders", nargs="+", type=Path)
    ap.add_argument("--no-mcap", action="store_true")
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.1f}")
    for folder in args.folders:
        log = read_log(find_log(folder))
        plan = None
        if log.kind != "plan":
            from suturecli.planning.planner import plan_task

            start = time.perf_counter()
            plan = plan_task(folder_task(folder, None))
            print(f"{folder}: plan again {time.perf_counter() - start:.2f} s")
        start = time.perf_counter()
        path = write_view(folder, plan=plan)
        took = time.perf_counter() - start
        text = path.read_text(encoding="utf-8")
        blob = json.loads(re.search(r'type="application/json">(.*?)</script>', text, re.DOTALL).group(1)
                          .replace("<\\/", "</"))
        page_q = np.stack([np.frombuffer(base64.b64decode(c), dtype="<f8") for c in blob["q"]], axis=1)
        print(f"{folder}: {log.kind}, {len(log.t_s)} rows; view.html {path.stat().st_size / 1e6:.2f} MB in "
              f"{took:.2f} s; |page q - CSV q| max {np.max(np.abs(page_q - log.q)):.3g} rad")
        if args.no_mcap:
            continue
        from mcap.reader import make_reader
        from mcap_ros2.decoder import DecoderFactory

        from suturecli.replay.view import export_mcap

        start = time.perf_counter()
        mcap, counts = export_mcap(folder)
        took = time.perf_counter() - start
        with mcap.open("rb") as fh:
            q = np.array([m.position for _, ch, _, m in make_reader(fh, decoder_factories=[DecoderFactory()])
                          .iter_decoded_messages(topics=["/joint_states"])])
        print(f"{folder}: replay.mcap {mcap.stat().st_size / 1e6:.2f} MB in {took:.2f} s "
              f"(a sim or run folder: planning again included); |MCAP q - CSV q| max {np.max(np.abs(q - log.q)):.3g} rad; messages: "
              + ", ".join(f"{t} {n}" for t, n in sorted(counts.items())) + f"; total {sum(counts.values())}")


if __name__ == "__main__":
    main()
