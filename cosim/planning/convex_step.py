"""The convex step of the sequential convex programme: one cvxpy problem per shape, built once (DPP).

Variables: the 3 free coordinates z of :class:`~cosim.planning.transition_problem.TransitionProblem`.
Every matrix that depends on the timing, the obstacles or the linearisation point is a cvxpy Parameter, so
one compiled problem serves every (T, T_s), every replanning cycle and every iteration of the same shape
(number of collocation points, number of obstacles). Solving only updates parameter values.

    minimise   || R z + r ||^2  +  || ( G z + g )_+ ||^2
    subject to | A2 z + a2 | <= a_lim,   | A3 z + a3 | <= j_lim          (comfort bounds, eq. 5)
               | S z - s_c | <= rho                                      (trust region on d(t_k))

Two interchangeable implementations with the same ``load`` / ``solve`` interface, chosen by
``PlannerParameters.solver``: :class:`ConvexStep` (cvxpy, solver CLARABEL or OSQP) and
:class:`ActiveSetStep` (``ACTIVE_SET``, the dense solver of :mod:`cosim.planning.active_set_qp`, which
solves the same problem exactly; tests check that the two agree).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cosim.planning.active_set_qp import QpSolution, solve_hinge_qp
from cosim.planning.transition_problem import Linearisation, TransitionProblem

TRUST_RADIUS_UNBOUNDED = 1e3  # [m]
ACTIVE_SET = "ACTIVE_SET"      # solver name of the dense active-set step


@dataclass
class StepResult:
    z: np.ndarray | None
    status: str


class ConvexStep:
    """A cached, parameterised QP for a given number of collocation points and safety rows."""

    def __init__(self, samples: int, safety_rows: int, solver: str) -> None:
        import cvxpy as cp  # only the cvxpy solvers need it (0.8 s to import); ACTIVE_SET does not

        self._cp = cp
        self.solver = solver.upper()
        n = samples
        self.z = cp.Variable(3)
        self.jerk_matrix = cp.Parameter((6, 3))
        self.jerk_offset = cp.Parameter(6)
        self.acc_matrix = cp.Parameter((n, 3))
        self.acc_offset = cp.Parameter(n)
        self.acc_limit = cp.Parameter(n, nonneg=True)
        self.jerk_rows = cp.Parameter((n, 3))
        self.jerk_rows_offset = cp.Parameter(n)
        self.jerk_limit = cp.Parameter(n, nonneg=True)
        self.position_matrix = cp.Parameter((n, 3))
        self.position_centre = cp.Parameter(n)
        self.radius = cp.Parameter(nonneg=True)
        objective = cp.sum_squares(self.jerk_matrix @ self.z + self.jerk_offset)
        constraints = []
        if safety_rows:
            # ||(G z + g)_+||^2 written with a slack t >= G z + g, t >= 0, so the step is a plain QP
            # (quadratic objective, linear constraints) that the solver takes without cone lifting.
            self.safety_matrix = cp.Parameter((safety_rows, 3))
            self.safety_offset = cp.Parameter(safety_rows)
            slack = cp.Variable(safety_rows, nonneg=True)
            objective = objective + cp.sum_squares(slack)
            constraints.append(slack >= self.safety_matrix @ self.z + self.safety_offset)
        constraints += [
            cp.abs(self.acc_matrix @ self.z + self.acc_offset) <= self.acc_limit,
            cp.abs(self.jerk_rows @ self.z + self.jerk_rows_offset) <= self.jerk_limit,
            cp.abs(self.position_matrix @ self.z - self.position_centre) <= self.radius,
        ]
        self.problem = cp.Problem(cp.Minimize(objective), constraints)
        assert self.problem.is_dpp()
        self.safety_rows = safety_rows

    def load(self, problem: TransitionProblem) -> None:
        """Set the parameters that depend only on the timing and the obstacles."""
        self.jerk_matrix.value = problem.jerk_factor_z
        self.jerk_offset.value = problem.jerk_factor_offset
        self.acc_matrix.value = problem.basis_z[2]
        self.acc_offset.value = problem.basis_offset[2]
        self.acc_limit.value = problem.acc_limit
        self.jerk_rows.value = problem.basis_z[3]
        self.jerk_rows_offset.value = problem.basis_offset[3]
        self.jerk_limit.value = problem.jerk_limit
        self.position_matrix.value = problem.basis_z[0]

    def solve(self, problem: TransitionProblem, centre: np.ndarray, radius: float,
              model: Linearisation | None) -> StepResult:
        self.position_centre.value = problem.basis_z[0] @ centre
        self.radius.value = radius
        if self.safety_rows:
            assert model is not None
            self.safety_matrix.value = model.gradient
            self.safety_offset.value = model.offset
        cp = self._cp
        try:
            self.problem.solve(solver=self.solver, warm_start=True)
        except cp.error.SolverError as exc:
            return StepResult(None, f"solver_error: {exc}")
        status = self.problem.status
        if status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or self.z.value is None:
            return StepResult(None, str(status))
        z = np.asarray(self.z.value, dtype=float)
        if not np.all(np.isfinite(z)):
            return StepResult(None, "non_finite")
        return StepResult(z, str(status))


class ActiveSetStep:
    """The same convex step solved by the dense active-set method (no cvxpy, nothing to compile).

    The comfort bounds become the rows of A z <= b once per :meth:`load`; the trust-region rows are added
    per :meth:`solve`. The frozen hinge set of the Newton method starts from the rows that are positive at
    the linearisation point.
    """

    def __init__(self) -> None:
        self._comfort_matrix = np.zeros((0, 3))
        self._comfort_bound = np.zeros(0)
        self._jerk_matrix = np.zeros((0, 3))
        self._jerk_offset = np.zeros(0)
        self._position_matrix = np.zeros((0, 3))

    def load(self, problem: TransitionProblem) -> None:
        """Set the matrices that depend only on the timing and the obstacles."""
        acc, acc_offset = problem.basis_z[2], problem.basis_offset[2]
        jerk, jerk_offset = problem.basis_z[3], problem.basis_offset[3]
        self._comfort_matrix = np.vstack([acc, -acc, jerk, -jerk])
        self._comfort_bound = np.concatenate([problem.acc_limit - acc_offset, problem.acc_limit + acc_offset,
                                              problem.jerk_limit - jerk_offset, problem.jerk_limit + jerk_offset])
        self._jerk_matrix = problem.jerk_factor_z
        self._jerk_offset = problem.jerk_factor_offset
        self._position_matrix = problem.basis_z[0]

    def solve(self, problem: TransitionProblem, centre: np.ndarray, radius: float,
              model: Linearisation | None) -> StepResult:
        """The step; an unbounded trust region (TRUST_RADIUS_UNBOUNDED, kilometres) is first left out of the
        rows and put in only if the step leaves it (the same minimiser, with a third fewer rows)."""
        gradient = model.gradient if model is not None else np.zeros((0, 3))
        offset = model.offset if model is not None else np.zeros(0)
        position = self._position_matrix
        centre_position = position @ centre
        if radius >= TRUST_RADIUS_UNBOUNDED:
            solution = solve_hinge_qp(self._jerk_matrix, self._jerk_offset, gradient, offset, self._comfort_matrix,
                                      self._comfort_bound, centre)
            if solution.z is None or np.max(np.abs(position @ solution.z - centre_position)) <= radius:
                return _step(solution)
        matrix = np.vstack([self._comfort_matrix, position, -position])
        bound = np.concatenate([self._comfort_bound, radius + centre_position, radius - centre_position])
        return _step(solve_hinge_qp(self._jerk_matrix, self._jerk_offset, gradient, offset, matrix, bound, centre))


def _step(solution: QpSolution) -> StepResult:
    if solution.z is None or not np.all(np.isfinite(solution.z)):
        return StepResult(None, solution.status)
    return StepResult(solution.z, solution.status)


class ConvexStepCache:
    """One step per (samples, safety rows, solver); building a cvxpy :class:`ConvexStep` costs ~10-50 ms."""

    def __init__(self) -> None:
        self._steps: dict[tuple[int, int, str], ConvexStep | ActiveSetStep] = {}

    def get(self, samples: int, safety_rows: int, solver: str) -> ConvexStep | ActiveSetStep:
        name = solver.upper()
        key = (0, 0, name) if name == ACTIVE_SET else (samples, safety_rows, name)
        if key not in self._steps:
            self._steps[key] = ActiveSetStep() if name == ACTIVE_SET else ConvexStep(samples, safety_rows, solver)
        return self._steps[key]


SHARED_CACHE = ConvexStepCache()
