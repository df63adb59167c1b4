"""What every local batch worker loads before its first job: the planning and simulation pipeline.

With the fork-server start method (Linux, macOS) this module is the fork server's preload: the server
imports it once (numpy, SciPy, Pinocchio, PyBullet, the pipeline) and every worker is forked from it with
all of that already in memory, so N workers cost one import, not N imports competing for the same cores,
and exit at once (a fork-server child ends with os._exit). Importing it also makes the process headless
and single-threaded, which is why it is imported before anything else that loads numpy.
`preload_figures` adds matplotlib for batches that draw figures.
"""

from __future__ import annotations

import gc
import os

# N single-job processes already fill N cores; threaded BLAS on top would only oversubscribe them. These
# are read when numpy loads its BLAS, so they are set before anything below imports numpy.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
os.environ["MPLBACKEND"] = "Agg"  # workers draw PNGs only; never look for a display

import numpy  # noqa: F401

from ..analysis.evaluation import check_acceptance  # noqa: F401
from ..files.writers import write_csv  # noqa: F401
from ..planning.planner import plan_task  # noqa: F401
from ..sim import config, results, runner  # noqa: F401
from ..sim.plant import import_pybullet
from ..spec.task_file import load_task  # noqa: F401
from ..workflows import plan_job, sim_job  # noqa: F401  execute_plan, execute_sim

import_pybullet()  # imported lazily by the plant; here without its banner on stdout

# Everything above lives as long as the worker. Frozen, it is never scanned by a forked worker's cyclic GC,
# whose writes to the objects' GC headers would otherwise copy their memory pages out of the fork server.
gc.freeze()
