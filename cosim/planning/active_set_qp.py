"""A dense solver for the small convex step: dual active set plus a finite Newton method on the hinge.

The convex step of the planner (:mod:`cosim.planning.convex_step`) has only 3 decision variables z and a
few hundred linear rows. Its problem is

    minimise   f(z) = || R z + r ||^2 + || (G z + g)_+ ||^2
    subject to A z <= b

with R of full column rank (the jerk integral is positive definite on the free junction state), so f is
strictly convex, piecewise quadratic and once continuously differentiable. Two nested methods:

* :func:`solve_least_squares_qp`, the dual active-set method of Goldfarb & Idnani (Math. Programming
  27, 1983) for min ||K z + k||^2 s.t. A z <= b with K of full column rank, run in the coordinates of the
  QR factor of K (identity Hessian). It starts at the unconstrained minimum, adds the most violated row,
  and keeps the active normals linearly independent (at most n of them), so every step is a solve with an
  at most n x n matrix; it needs no feasible start and detects infeasibility. Rows are scaled to unit
  norm in those coordinates, so "most violated" does not depend on the physical unit of a row.
* :func:`solve_hinge_qp`, a finite Newton method (Mangasarian's, for piecewise quadratics): freeze the set
  of hinge rows that are positive at the current point, solve that quadratic model exactly under A z <= b,
  then do an exact line search of the true f along the segment to the model's solution (f is convex
  piecewise quadratic along a line: its slope is piecewise linear and is located exactly between its
  breakpoints). It stops when the model's solution keeps the frozen set, which is the KKT condition of
  the true problem, because outside the frozen set the hinge rows contribute neither value nor gradient.

All points returned as "optimal" satisfy A z <= b up to a relative ``tolerance`` and the KKT conditions of
f with the returned multipliers (one per row of A, >= 0, zero off the active set), up to rounding.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

try:  # optional (not a dependency): DAQP, an MIT-licensed dual active-set QP solver in C, as the inner solver
    import daqp  # of the finite-Newton loop when asked for (solve_hinge_qp(..., inner="daqp"))
except ImportError:  # pragma: no cover
    daqp = None

FEASIBILITY_TOLERANCE = 1e-10   # largest accepted violation of a unit-norm row, relative to the size
                                # of the unconstrained minimiser in the scaled coordinates (see below)
DEPENDENCE_TOLERANCE = 1e-12    # squared norm of a unit normal's part outside the active span below which
                                # it counts as linearly dependent on the active normals
RANK_TOLERANCE = 1e-10          # relative size of a QR diagonal entry below which K is rank-deficient
MAX_NEWTON_STEPS = 50
STEP_TOLERANCE = 1e-10         # relative Newton step (and line-search fraction) treated as zero


@dataclass(frozen=True)
class QpSolution:
    """Result of a solve: z (None unless a point was found), status, multipliers of the rows of A."""

    z: np.ndarray | None
    status: str                 # "optimal", "optimal_inaccurate", "infeasible" or "max_iterations"
    multipliers: np.ndarray     # (rows,) >= 0, for the rows of A as given (not scaled)
    iterations: int             # active-set changes (QP) or Newton steps (hinge)


def _y_coordinates(factor: np.ndarray, offset: np.ndarray, matrix: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The coordinates y = T z of the QR factor K = Q T that both solvers work in: (T, Q'k, the rows A T^-1,
    their norms, which norms are non-zero). A rank-deficient K gets a ridge of RANK_TOLERANCE * |K| on z."""
    n = matrix.shape[1]
    orthogonal, triangular = np.linalg.qr(factor)
    diagonal = np.abs(np.diag(triangular))
    if diagonal.size < n or diagonal.min() <= RANK_TOLERANCE * max(float(diagonal.max(initial=0.0)), 1.0):
        ridge = RANK_TOLERANCE * max(float(np.max(np.abs(factor), initial=0.0)), 1.0)
        factor, offset = np.vstack([factor, ridge * np.eye(n)]), np.concatenate([offset, np.zeros(n)])
        orthogonal, triangular = np.linalg.qr(factor)
    centre = orthogonal.T @ offset
    scaled = np.linalg.solve(triangular.T, matrix.T).T         # A T^-1: the rows of A in y coordinates
    norms = np.sqrt(np.einsum("ij,ij->i", scaled, scaled))
    return triangular, centre, scaled, norms, norms > 0.0


def solve_least_squares_qp(factor: np.ndarray, offset: np.ndarray, matrix: np.ndarray, bound: np.ndarray,
                           *, tolerance: float = FEASIBILITY_TOLERANCE) -> QpSolution:
    """min ||K z + k||^2 s.t. A z <= b, K of full column rank (Goldfarb-Idnani dual active-set method).

    Works in the coordinates y = T z of the QR factorisation K = Q T, where the objective is
    ||y + Q'k||^2 + const (identity Hessian): the conditioning of K then enters only through the rows
    A T^-1, which are scaled to unit norm, and no normal equations are formed (safety rows of the
    Euclidean TTC model can be 1e8 times larger than the jerk rows). A rank-deficient K (lambda1 = 0 and
    no positive hinge row) gets a ridge of RANK_TOLERANCE * |K| on z, the minimum-norm tie-break.
    """
    rows, n = matrix.shape
    triangular, centre, scaled, norms, nonzero = _y_coordinates(factor, offset, matrix)
    if np.any(~nonzero & (bound < -tolerance)):
        return QpSolution(None, "infeasible", np.zeros(rows), 0)
    safe = np.where(nonzero, norms, 1.0)
    normals = np.where(nonzero[:, None], scaled / safe[:, None], 0.0)
    limits = np.where(nonzero, bound / safe, np.inf)
    y = -centre                       # the unconstrained minimum
    accepted = tolerance * (1.0 + float(np.max(np.abs(centre), initial=0.0)))   # relative to the scale of y
    active: list[int] = []
    weights = np.zeros(0)             # multipliers of the active unit rows for 1/2 ||y + centre||^2
    max_iterations = 10 * (rows + n) + 10
    for iteration in range(max_iterations):
        violation = normals @ y - limits
        violation[active] = -np.inf   # active rows hold with equality (up to rounding)
        p = int(np.argmax(violation)) if rows else -1
        if p < 0 or violation[p] <= accepted:
            multipliers = np.zeros(rows)
            multipliers[active] = 2.0 * weights / safe[active]   # for ||K z + k||^2 and the rows as given
            return QpSolution(np.linalg.solve(triangular, y), "optimal", multipliers, iteration)
        normal = normals[p]
        added = 0.0                   # multiplier of row p while it is being added
        for _ in range(n + 2):        # each partial step drops one of at most n active rows
            if active:
                basis = normals[active]                              # (k, n)
                change = -np.linalg.solve(basis @ basis.T, basis @ normal)
                step = -(normal + basis.T @ change)                  # minus the projection of the normal
            else:
                change = np.zeros(0)
                step = -normal
            curvature = float(-normal @ step)                        # |projected normal|^2 in [0, 1]
            independent = curvature > DEPENDENCE_TOLERANCE
            full = (float(normal @ y) - limits[p]) / curvature if independent else np.inf
            blocking = np.flatnonzero(change < 0.0)
            partial, drop = np.inf, -1
            if blocking.size:
                ratios = weights[blocking] / -change[blocking]
                k = int(np.argmin(ratios))
                partial, drop = float(ratios[k]), int(blocking[k])
            length = min(full, partial)
            if not np.isfinite(length):
                return QpSolution(None, "infeasible", np.zeros(rows), iteration)
            if independent:
                y = y + length * step
            weights = weights + length * change
            added += length
            if full <= partial:
                active.append(p)
                weights = np.append(weights, added)
                break
            del active[drop]
            weights = np.delete(weights, drop)
    return QpSolution(None, "max_iterations", np.zeros(rows), max_iterations)


def solve_least_squares_qp_daqp(factor: np.ndarray, offset: np.ndarray, matrix: np.ndarray, bound: np.ndarray,
                                *, tolerance: float = FEASIBILITY_TOLERANCE) -> QpSolution:
    """The problem of :func:`solve_least_squares_qp`, solved by DAQP (Arnström, Bemporad & Axehill, IEEE TAC
    2022; a dual active-set method in C) in the same coordinates: y = T z of the QR factor K = Q T, the rows
    A T^-1 scaled to unit norm, so the Hessian DAQP factorises is 2 I whatever the conditioning of K (safety
    rows of the Euclidean TTC model can be 1e8 times larger than the jerk rows). Same tolerance, same
    multipliers (for ||K z + k||^2 and the rows as given). Optional (the daqp package); cross-checked against
    :func:`solve_least_squares_qp` on the planner's own QPs (tests/test_planning_oracles.py)."""
    rows, n = matrix.shape
    triangular, centre, scaled, norms, nonzero = _y_coordinates(factor, offset, matrix)
    if np.any(~nonzero & (bound < -tolerance)):
        return QpSolution(None, "infeasible", np.zeros(rows), 0)
    accepted = tolerance * (1.0 + float(np.max(np.abs(centre), initial=0.0)))
    kept = np.flatnonzero(nonzero & np.isfinite(bound))
    safe = norms[kept]
    normals = np.ascontiguousarray(scaled[kept] / safe[:, None])
    limits = bound[kept] / safe
    y, _, flag, info = daqp.solve(_TWO_IDENTITY[n], 2.0 * centre, normals, limits, np.full(kept.size, -_DAQP_INF),
                                  np.zeros(kept.size, dtype=np.int32), primal_tol=accepted)
    if flag != 1:
        status = "infeasible" if flag == -1 else f"daqp_exitflag_{flag}"
        return QpSolution(None, status, np.zeros(rows), int(info["iterations"]))
    multipliers = np.zeros(rows)
    multipliers[kept] = np.maximum(np.asarray(info["lam"])[: kept.size], 0.0) / safe
    return QpSolution(np.linalg.solve(triangular, y), "optimal", multipliers, int(info["iterations"]))


_TWO_IDENTITY = {n: 2.0 * np.eye(n) for n in range(1, 7)}
_DAQP_INF = 1e30  # DAQP reads a bound of this size as absent


def solve_hinge_qp(jerk_matrix: np.ndarray, jerk_offset: np.ndarray, hinge_matrix: np.ndarray,
                   hinge_offset: np.ndarray, matrix: np.ndarray, bound: np.ndarray, start: np.ndarray,
                   *, tolerance: float = FEASIBILITY_TOLERANCE, inner: str = "goldfarb-idnani") -> QpSolution:
    """min ||R z + r||^2 + ||(G z + g)_+||^2 s.t. A z <= b (finite Newton, see module docstring).

    ``start`` only chooses the first frozen hinge set (the rows positive there); it need not be feasible.
    ``inner``: the solver of each frozen-set QP, "goldfarb-idnani" (:func:`solve_least_squares_qp`, the default)
    or "daqp" (:func:`solve_least_squares_qp_daqp`; the daqp package must be installed). Measured on the
    benchmark's plans (benchmarks/plan_speed.py, seed 7, CPU time, paired case by case): DAQP solves the
    planner's inner QPs about 35 % faster (the same minimisers to 6e-16), which is 1 % of a plan on average
    and 3 % of the slowest 5 % of plans: the QP is not where a plan's time goes, so it is not the default and
    not a dependency.
    """
    solve_model = _inner_solver(inner)
    positive = hinge_matrix @ start + hinge_offset > 0.0
    z: np.ndarray | None = None
    for iteration in range(1, MAX_NEWTON_STEPS + 1):
        factor = np.vstack([jerk_matrix, hinge_matrix[positive]])
        offset = np.concatenate([jerk_offset, hinge_offset[positive]])
        model = solve_model(factor, offset, matrix, bound, tolerance=tolerance)
        if model.z is None:
            return QpSolution(None, model.status, model.multipliers, iteration)
        length = 1.0
        candidate = model.z
        if z is not None:
            direction = model.z - z
            length = _exact_line_search(jerk_matrix, jerk_offset, hinge_matrix, hinge_offset, z, direction)
            tiny = float(np.max(np.abs(direction))) <= STEP_TOLERANCE * (1.0 + float(np.max(np.abs(z))))
            if length <= 0.0 or tiny:
                # no descent left along the model's direction: z is a KKT point up to rounding, and so is the
                # model's solution next to it, whose multipliers are exact for the model
                terms = (jerk_matrix, jerk_offset, hinge_matrix, hinge_offset)
                if _objective(model.z, *terms) <= _objective(z, *terms) * (1.0 + STEP_TOLERANCE):
                    return QpSolution(model.z, "optimal", model.multipliers, iteration)
                return QpSolution(z, "optimal_inaccurate", model.multipliers, iteration)
            length = 1.0 if length > 1.0 - STEP_TOLERANCE else length
            candidate = z + length * direction
        now_positive = hinge_matrix @ candidate + hinge_offset > 0.0
        if length == 1.0 and np.array_equal(now_positive, positive):
            return QpSolution(candidate, "optimal", model.multipliers, iteration)
        z, positive = candidate, now_positive
    assert z is not None
    return QpSolution(z, "optimal_inaccurate", np.zeros(matrix.shape[0]), MAX_NEWTON_STEPS)


def _inner_solver(name: str):  # noqa: ANN202 (one of the two least-squares QP solvers)
    if name == "daqp":
        if daqp is None:
            raise ImportError("the daqp package is not installed (pip install daqp)")
        return solve_least_squares_qp_daqp
    if name == "goldfarb-idnani":
        return solve_least_squares_qp
    raise ValueError(f"unknown inner QP solver {name!r} (expected goldfarb-idnani or daqp)")


def _objective(z: np.ndarray, jerk_matrix: np.ndarray, jerk_offset: np.ndarray, hinge_matrix: np.ndarray,
               hinge_offset: np.ndarray) -> float:
    """f(z) = ||R z + r||^2 + ||(G z + g)_+||^2."""
    jerk = jerk_matrix @ z + jerk_offset
    hinge = np.maximum(hinge_matrix @ z + hinge_offset, 0.0)
    return float(jerk @ jerk + hinge @ hinge)


def _exact_line_search(jerk_matrix: np.ndarray, jerk_offset: np.ndarray, hinge_matrix: np.ndarray,
                       hinge_offset: np.ndarray, z: np.ndarray, direction: np.ndarray) -> float:
    """argmin over t in [0, 1] of f(z + t direction); f' along the line is piecewise linear, nondecreasing."""
    jerk_now, jerk_rate = jerk_matrix @ z + jerk_offset, jerk_matrix @ direction
    hinge_now, hinge_rate = hinge_matrix @ z + hinge_offset, hinge_matrix @ direction
    base, curvature = float(jerk_rate @ jerk_now), float(jerk_rate @ jerk_rate)

    def slopes(t: np.ndarray) -> np.ndarray:   # half the derivative of f along the line at times t
        values = np.maximum(hinge_now[None, :] + t[:, None] * hinge_rate[None, :], 0.0)
        return base + t * curvature + values @ hinge_rate

    ends = slopes(np.array([0.0, 1.0]))
    if ends[1] <= 0.0:
        return 1.0
    if ends[0] >= 0.0:
        return 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        crossings = -hinge_now / hinge_rate
    inside = np.sort(crossings[(crossings > 0.0) & (crossings < 1.0)])
    knots = np.concatenate([[0.0], inside, [1.0]])
    values = slopes(knots)
    j = int(np.argmax(values > 0.0))       # first knot with a positive slope (j >= 1)
    t0, t1, s0, s1 = knots[j - 1], knots[j], values[j - 1], values[j]
    return float(t0 - s0 * (t1 - t0) / (s1 - s0))


def kkt_residual(solution: QpSolution, jerk_matrix: np.ndarray, jerk_offset: np.ndarray,
                 hinge_matrix: np.ndarray, hinge_offset: np.ndarray, matrix: np.ndarray,
                 bound: np.ndarray) -> dict[str, float]:
    """Largest violations of the KKT conditions of :func:`solve_hinge_qp` at a returned point.

    Keys: ``stationarity`` (|grad f + A' lambda|), ``primal`` (max of A z - b, 0), ``dual`` (max of -lambda, 0),
    ``complementarity`` (max |lambda_i (A z - b)_i|).
    """
    assert solution.z is not None
    z, multipliers = solution.z, solution.multipliers
    gradient = 2.0 * jerk_matrix.T @ (jerk_matrix @ z + jerk_offset)
    gradient = gradient + 2.0 * hinge_matrix.T @ np.maximum(hinge_matrix @ z + hinge_offset, 0.0)
    slack = matrix @ z - bound
    return {
        "stationarity": float(np.max(np.abs(gradient + matrix.T @ multipliers))),
        "primal": float(max(np.max(slack, initial=0.0), 0.0)),
        "dual": float(max(-np.min(multipliers, initial=0.0), 0.0)),
        "complementarity": float(np.max(np.abs(multipliers * slack), initial=0.0)),
    }


__all__ = ["QpSolution", "kkt_residual", "solve_hinge_qp", "solve_least_squares_qp", "solve_least_squares_qp_daqp"]
