"""What a local batch worker loads before its first job, imported once per worker pool.

With the fork-server start method (Linux, macOS) this module is the fork server's preload: the server
imports it once (~1 s: numpy, scipy, Pinocchio, PyBullet, matplotlib, the pipeline) and every worker is
forked from it with all of that already in memory, so N workers cost one import, not N imports
competing for the same cores, and exit at once (a fork-server child ends with os._exit). Importing it
also makes the process headless and single-threaded, which is why it must be imported before numpy.
"""

from __future__ import annotations

import gc
import os

# N single-job processes already fill N cores; threaded BLAS on top would only oversubscribe them. These
# are read when numpy loads its BLAS, so they are set before anything below imports numpy.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
os.environ["MPLBACKEND"] = "Agg"  # workers draw PNGs only; never look for a display

import matplotlib.pyplot  # noqa: F401  per-task figures
import numpy  # noqa: F401

from ..commands import plan, sim  # noqa: F401  execute_plan, execute_sim
from ..evaluate import check_acceptance  # noqa: F401
from ..outputs import write_csv  # noqa: F401
from ..planner import plan_task  # noqa: F401
from ..plots import plan_figures  # noqa: F401
from ..sim import config, results, runner  # noqa: F401
from ..sim.figures import sim_figures  # noqa: F401
from ..sim.plant import import_pybullet
from ..task import load_task  # noqa: F401

import_pybullet()  # imported lazily by the plant; here without its banner on stdout

# Everything above lives as long as the worker. Frozen, it is never scanned by a forked worker's cyclic GC,
# whose writes to the objects' GC headers would otherwise copy their memory pages out of the fork server.
gc.freeze()
