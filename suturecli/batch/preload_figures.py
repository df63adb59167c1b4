"""What a local batch worker that draws per-task figures loads besides the pipeline: matplotlib (Agg).

A second fork-server preload (see `preload_pipeline`), left out of `--no-figures` batches, whose workers
then start ~0.25 s sooner.
"""

from __future__ import annotations

import gc

from . import preload_pipeline  # noqa: F401  first: headless, single-threaded

# isort: split
import matplotlib.pyplot  # noqa: F401  (after the pipeline's environment settings)

from ..figures.plan_figures import plan_figure_jobs  # noqa: F401
from ..figures.pool import start_figures  # noqa: F401
from ..figures.sim_figures import sim_figure_jobs  # noqa: F401

gc.freeze()  # as in preload_pipeline
