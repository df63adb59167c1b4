"""`suture commission` against the default emulator and each quirk: what it finds and how long it takes.

    python benchmarks/commission_quirks.py            # default + every quirk, one table
    python benchmarks/commission_quirks.py no-tag-push packet-join:6

Each commission runs as the command a user types (a subprocess) against an emulator on 127.0.0.1.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from suturecli.emulator.server import Emulator

QUIRKS = ["status-no-keepalive", "stop0-current-packet", "no-tag-push", "stale-tags", "slow-stop-reply:0.25",
          "packet-join:6", "status-block-refused", "data-timeout:0.3", "exit-keeps-motion"]
SHORT = {"tmsta_keeps_node_alive": "tmsta", "data_timeout_s": "timeout", "node_exit_stops_motion": "exit stops",
         "node_exit_stop_s": "exit->rest", "stop_clear_all_option": "stop opt", "stop_reply_s": "stop reply",
         "tag_push": "push", "stale_tags_after_stop": "stale", "min_points_per_packet": "min pts",
         "status_block_read": "block", "ok": "ok"}


def commission(quirks: list[str], out: Path) -> tuple[int, float, dict]:
    with Emulator("tm5-700-lnd", quirks=quirks) as emu:
        t0 = time.monotonic()
        p = subprocess.run([sys.executable, "-m", "suturecli", "commission", "--robot", "127.0.0.1", "--tm-port",
                            str(emu.tm_port), "--modbus-port", str(emu.modbus_port), "--servo",
                            f"127.0.0.1:{emu.servo_port}", "--yes", "--out", str(out)], check=False, capture_output=True, text=True)
        wall = time.monotonic() - t0
    found = json.loads((out / "commission.json").read_text()) if (out / "commission.json").exists() else {}
    return p.returncode, wall, found


def main() -> None:
    names = sys.argv[1:] or QUIRKS
    print("| emulator | exit | wall s | " + " | ".join(SHORT.values()) + " |")
    print("|---" * (len(SHORT) + 3) + "|")
    with tempfile.TemporaryDirectory() as tmp:
        for i, name in enumerate(["(default)", *names]):
            out = Path(tmp) / str(i)
            code, wall, found = commission([] if name == "(default)" else [name], out)
            cells = [json.dumps(found.get(k)) for k in SHORT]
            print(f"| {name} | {code} | {wall:.1f} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
