"""Start-up time of `suture --help` (goal < 0.3 s: heavy imports are lazy).

Usage: python benchmarks/cli_startup.py [--repeats N]
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
import time


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=10)
    args = parser.parse_args()
    exe = shutil.which("suture")
    cmd = [exe, "--help"] if exe else [sys.executable, "-m", "suturecli", "--help"]
    subprocess.run(cmd, capture_output=True, check=True)  # warm the file cache
    times = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        subprocess.run(cmd, capture_output=True, check=True)
        times.append(time.perf_counter() - t0)
    print(f"suture_help_s: {statistics.median(times):.3f} (median of {args.repeats}, min {min(times):.3f})")
    probe = ("import sys, suturecli.cli; "
             "print(sorted(m for m in ('pinocchio', 'pybullet', 'matplotlib', 'numpy', 'scipy') if m in sys.modules))")
    heavy = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout.strip()
    print(f"heavy_modules_imported_by_cli: {heavy}")


if __name__ == "__main__":
    main()
