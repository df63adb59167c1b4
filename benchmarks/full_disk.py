"""Each command onto a full disk: exit code, the error line, what is left (issue 20 item 3). Root only.

Usage: python benchmarks/full_disk.py [--size 512k]

For each command a fresh tmpfs of --size is mounted and filled (a filler file written until ENOSPC, then
`--free` bytes released, so the first few files fit and a later one does not); the command writes into it.
Prints per command the exit code (goal: 1, or 3 for a run), the number of stderr lines (goal 1), the line,
and the files left in its folder (no temporary `.NAME...tmp` file, no half file). `suture run` is not
included (it needs an emulator and real time: tests/test_row_writer.py covers run.csv on a full disk).
"""

from __future__ import annotations

import argparse
import errno
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _fill(mnt: Path, free: int) -> None:
    with (mnt / "filler").open("wb") as fh:
        try:
            while True:
                fh.write(b"\0" * 65536)
                fh.flush()
        except OSError as exc:
            if exc.errno != errno.ENOSPC:
                raise
    size = (mnt / "filler").stat().st_size
    os.truncate(mnt / "filler", max(0, size - free))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", default="512k")
    ap.add_argument("--free", type=int, default=64 * 1024, help="bytes left free after filling")
    args = ap.parse_args()
    exe = str(Path(sys.executable).with_name("suture"))
    task = str(ROOT / "tasks" / "single-stitch.yaml")
    commands = {
        "plan": ["plan", task, "--out", "{out}"],
        "plan --no-figures": ["plan", task, "--out", "{out}", "--no-figures"],
        "sim --no-figures": ["sim", task, "--headless", "--out", "{out}", "--no-figures"],
        "batch --no-figures": ["batch", task, "--out", "{out}", "--no-figures", "--workers", "1"],
        "init": ["init", "{out}/my-task"],
    }
    with tempfile.TemporaryDirectory() as tmp:
        for name, cmd in commands.items():
            mnt = Path(tmp) / name.replace(" ", "_")
            mnt.mkdir()
            mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={args.size}", "tmpfs", str(mnt)],
                                     check=False, capture_output=True, text=True)
            if mounted.returncode != 0:
                sys.exit(f"cannot mount a tmpfs: {mounted.stderr.strip()}")
            try:
                _fill(mnt, args.free)
                out = mnt / "out"
                out.mkdir()
                done = subprocess.run([exe, *(c.format(out=out) for c in cmd)], check=False, capture_output=True,
                                      text=True, cwd=tmp, timeout=900)
                lines = done.stderr.strip().splitlines()
                left = sorted(str(p.relative_to(out)) for p in out.rglob("*"))
                print(f"{name}: exit {done.returncode}, {len(lines)} stderr line(s): "
                      f"{lines[-1] if lines else ''}\n    left: {', '.join(left) or 'nothing'}")
            finally:
                subprocess.run(["umount", "-l", str(mnt)], check=False)


if __name__ == "__main__":
    main()
