"""Multiple-comparison adjustments of p-values: Holm written out (no statsmodels), Benjamini-Hochberg from
scipy (``scipy.stats.false_discovery_control``).

Both functions take the family to be every finite p-value in the input; NaN entries are not part of the
family and stay NaN. Adjusted values are capped at 1 and returned in the input order.
"""

from __future__ import annotations

import numpy as np
from scipy import stats


def _family(p_values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    p = np.asarray(p_values, dtype=float)
    if np.any((p[~np.isnan(p)] < 0) | (p[~np.isnan(p)] > 1)):
        raise ValueError("p-values must lie in [0, 1]")
    members = np.flatnonzero(~np.isnan(p))
    return p, members


def _ordered_family(p_values: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(p, an all-NaN result array, indices of the family members sorted by ascending p)."""
    p, members = _family(p_values)
    order = members[np.argsort(p[members], kind="stable")]
    return p, np.full(p.shape, np.nan), order


def holm_adjust(p_values: np.ndarray) -> np.ndarray:
    """Holm step-down adjustment (family-wise error rate).

    With the m family p-values sorted ascending, ``p_(1) <= ... <= p_(m)``:
    ``adj_(i) = max_{j <= i} min(1, (m - j + 1) * p_(j))``.
    """
    p, adjusted, order = _ordered_family(p_values)
    m = order.size
    if m == 0:
        return adjusted
    multipliers = m - np.arange(m)  # m, m-1, ..., 1
    adjusted[order] = np.minimum(1.0, np.maximum.accumulate(multipliers * p[order]))
    return adjusted


def benjamini_hochberg_adjust(p_values: np.ndarray) -> np.ndarray:
    """Benjamini-Hochberg step-up adjustment (false discovery rate).

    With the m family p-values sorted ascending: ``adj_(i) = min_{j >= i} min(1, m / j * p_(j))``.
    """
    p, members = _family(p_values)
    adjusted = np.full(p.shape, np.nan)
    if members.size:
        adjusted[members] = stats.false_discovery_control(p[members], method="bh")
    return adjusted
