"""The statistics of a set of trials: a binomial interval, error quantiles and rank sensitivities (scipy.stats)."""

from __future__ import annotations

import math

import numpy as np
from scipy import stats

QUANTILES = (("p50", 0.50), ("p95", 0.95), ("p99", 0.99))


def wilson_interval(successes: int, trials: int, level: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (eq. R5); (0, 1) without trials."""
    if trials == 0:
        return 0.0, 1.0
    z = float(stats.norm.ppf(0.5 + level / 2.0))
    p = successes / trials
    centre = (p + z * z / (2 * trials)) / (1 + z * z / trials)
    half = z / (1 + z * z / trials) * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials))
    # At p = 0 or 1 the bound is exactly 0 or 1; rounding would otherwise give 1 - 1e-16.
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == trials else min(1.0, centre + half)
    return low, high


def quantiles(values: np.ndarray) -> dict[str, float | None]:
    """p50/p95/p99 of the finite values (None without any)."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return {name: (float(np.quantile(v, q)) if v.size else None) for name, q in QUANTILES}


def spearman(x: np.ndarray, y: np.ndarray) -> float | None:
    """Spearman rank correlation of x with y over the finite pairs; None when either does not vary."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 3 or np.ptp(x[ok]) == 0.0 or np.ptp(y[ok]) == 0.0:
        return None
    return float(stats.spearmanr(x[ok], y[ok]).statistic)


def sensitivity(drawn: dict[str, np.ndarray], errors: dict[str, np.ndarray]) -> list[dict[str, object]]:
    """Each drawn value that varies, with its Spearman rho against each error, strongest (largest |rho|) first."""
    rows = []
    for key, x in drawn.items():
        rho = {name: spearman(x, y) for name, y in errors.items()}
        if all(r is None for r in rho.values()):
            continue
        rows.append({"value": key, **{f"rho_{name}": r for name, r in rho.items()}})
    return sorted(rows, key=lambda r: -max(abs(v) for k, v in r.items() if k != "value" and v is not None))
