"""The small dense QPs of the limit QP: min 1/2 z'Hz + g'z s.t. lower <= A z <= upper, z (f,), A (c, f).

Two backends: qpOASES through CasADi ``conic`` and OSQP through qpsolvers. A numerical failure of one is
handed to the other; only a QP a solver proves infeasible is "infeasible". qpOASES conics are cached per
(f, c) and per thread (a conic keeps hot-start state: never shared between threads); one that fails is
dropped, and a failed hot start is repeated from a cold start. Both print from C: stdout is silenced.
"""

from __future__ import annotations

import contextlib
import os
import sys
import threading
import time
import warnings
from collections import OrderedDict

import numpy as np

from ..caps import CAPS

_STDOUT_LOCK = threading.Lock()


@contextlib.contextmanager
def _silenced_stdout():
    """Send file descriptor 1 to /dev/null: qpOASES prints a licence banner from C++ per instance."""
    with _STDOUT_LOCK:
        sys.stdout.flush()
        saved = os.dup(1)
        try:
            with open(os.devnull, "w") as null:
                os.dup2(null.fileno(), 1)
            yield
        finally:
            os.dup2(saved, 1)
            os.close(saved)


class QPFailure(Exception):
    """A small QP the backend did not solve: kind 'infeasible' (proven by the solver), 'timeout', 'numerical', or
    'overflow' (its data are not finite); the backend asked first, and the solvers' statuses."""

    def __init__(self, kind: str, backend: str, status: str):
        super().__init__(status)
        self.kind, self.backend, self.status = kind, backend, status


_CONIC_CACHE_SIZE = 32
_THREAD = threading.local()  # per thread: an OrderedDict (free, constraints) -> conic, most recent last


def _conic(free: int, constraints: int):
    """A CasADi qpOASES conic for a dense QP with `free` unknowns and `constraints` rows, and whether it has
    been called before (qpOASES then hot-starts from its previous QP). One cache per thread: a conic keeps
    solver state between calls, so it is never shared between threads."""
    cache = getattr(_THREAD, "conics", None)
    if cache is None:
        cache = _THREAD.conics = OrderedDict()
    key = (free, constraints)
    solver = cache.get(key)
    if solver is not None:
        cache.move_to_end(key)
        return solver, True
    import casadi

    with _silenced_stdout():
        solver = casadi.conic(
            "limits_qp",
            "qpoases",
            {"h": casadi.Sparsity.dense(free, free), "a": casadi.Sparsity.dense(constraints, free)},
            {"printLevel": "none", "error_on_fail": False, "CPUtime": CAPS.qp_max_wall_time_s, "nWSR": 100000},
        )
        cache[key] = solver
        if len(cache) > _CONIC_CACHE_SIZE:  # freed here, silenced too
            cache.popitem(last=False)
    return solver, False


def _forget_conic(free: int, constraints: int) -> None:
    """Drop this thread's cached conic of that structure (after a failure its hot-start state is unusable).
    The caller holds no other reference: qpOASES prints the failure's messages when the solver is freed."""
    cache = getattr(_THREAD, "conics", None)
    if cache is not None:
        with _silenced_stdout():
            solver = cache.pop((free, constraints), None)
            del solver


def clear_solver_cache() -> None:
    """Drop this thread's cached qpOASES solvers (the next QPs start cold)."""
    cache = getattr(_THREAD, "conics", None)
    if cache is not None:
        with _silenced_stdout():
            cache.clear()


def _qpoases(hessian, gradient, a, lower, upper) -> tuple[np.ndarray, np.ndarray]:
    """qpOASES through this thread's cached conic. A failure drops that conic; a failed hot start (whose
    state came from an earlier, perhaps failed or unrelated, QP) is repeated once from a cold start."""
    free, constraints = hessian.shape[0], a.shape[0]
    while True:
        solver, warm = _conic(free, constraints)
        started = time.perf_counter()
        result = solver(h=hessian, g=gradient, a=a, lba=lower, uba=upper)
        stats = solver.stats()
        if stats.get("success", False):
            return np.asarray(result["x"]).ravel(), np.abs(np.asarray(result["lam_a"]).ravel())
        solver = None
        _forget_conic(free, constraints)
        if not warm:
            break
    reason = str(stats.get("return_status", "unknown"))
    status = f"qpOASES: {reason}"
    if "infeasib" in reason.lower():  # casadi's unified status says SOLVER_RET_UNKNOWN for these
        raise QPFailure("infeasible", "qpoases", status)
    if "time" in reason.lower() or "cpu" in reason.lower() or time.perf_counter() - started >= 0.9 * CAPS.qp_max_wall_time_s:
        raise QPFailure("timeout", "qpoases", status)
    raise QPFailure("numerical", "qpoases", status)


_OSQP_INFEASIBLE = ("primal infeasible", "primal infeasible inaccurate")
_OSQP_APPROXIMATE = ("solved inaccurate", "maximum iterations reached")  # x kept: the exact check decides


def _osqp(hessian, gradient, a, lower, upper) -> tuple[np.ndarray, np.ndarray]:
    """OSQP through qpsolvers (a new solver per call: no state is kept)."""
    import qpsolvers
    import scipy.sparse as sparse  # here, not at `import planner` (~0.1 s): only OSQP needs it

    problem = qpsolvers.Problem(sparse.csc_matrix(hessian), gradient, sparse.csc_matrix(np.vstack([a, -a])), np.concatenate([upper, -lower]))
    # osqp 1.x announces a future default of raise_error (we check `found`) and prints "Polishing not
    # needed" from C whatever `verbose` says; qpsolvers warns of every status but "solved" (reported below)
    with warnings.catch_warnings(), _silenced_stdout():
        warnings.simplefilter("ignore", PendingDeprecationWarning)
        warnings.filterwarnings("ignore", message="OSQP exited with status", category=UserWarning)
        solution = qpsolvers.solve_problem(
            problem, solver="osqp", verbose=False, eps_abs=1e-10, eps_rel=1e-10, polishing=True, max_iter=200000, time_limit=CAPS.qp_max_wall_time_s
        )
    info = (solution.extras or {}).get("info")
    reason = str(getattr(info, "status", "unknown"))
    if solution.x is not None and (solution.found or reason in _OSQP_APPROXIMATE) and np.isfinite(solution.x).all():
        duals = np.zeros(2 * a.shape[0]) if solution.z is None else np.asarray(solution.z, dtype=float)
        return np.asarray(solution.x, dtype=float), np.abs(duals[: a.shape[0]]) + np.abs(duals[a.shape[0] :])
    status = f"OSQP: {reason}"
    if reason in _OSQP_INFEASIBLE:
        raise QPFailure("infeasible", "osqp", status)
    if "time" in reason:
        raise QPFailure("timeout", "osqp", status)
    raise QPFailure("numerical", "osqp", status)


_BACKENDS = {"qpoases": _qpoases, "osqp": _osqp}
BACKEND_NAMES = {"qpoases": "casadi-qpoases", "osqp": "qpsolvers-osqp"}


def solve_small_qp(backend: str, hessian, gradient, a, lower, upper) -> tuple[np.ndarray, np.ndarray, str]:
    """min 1/2 z'Hz + g'z s.t. lower <= a z <= upper, by 'qpoases' or 'osqp': z (f,), the magnitudes of the
    rows' multipliers (c,), and the backend that solved it. Where the chosen backend fails numerically
    (not an infeasibility it proves), the other one is asked: its answer, or its proof of infeasibility,
    stands; the statuses of both are kept. Raises QPFailure."""
    if not all(np.isfinite(x).all() for x in (hessian, gradient, a, lower, upper)):
        raise QPFailure("overflow", backend, "the QP's data are not finite")
    try:
        return (*_call(backend, hessian, gradient, a, lower, upper), backend)
    except QPFailure as failure:
        if failure.kind != "numerical":
            raise
        first = failure
    other = "osqp" if backend == "qpoases" else "qpoases"
    try:
        return (*_call(other, hessian, gradient, a, lower, upper), other)
    except QPFailure as failure:
        raise QPFailure(failure.kind, backend, f"{first.status}; then {failure.status}") from None


def _call(backend: str, *qp_data) -> tuple[np.ndarray, np.ndarray]:
    """One backend on the QP; what it raises itself (CasADi's checks, OSQP's setup errors on extreme data) is a
    numerical failure too."""
    try:
        return _BACKENDS[backend](*qp_data)
    except QPFailure:
        raise
    except Exception as error:  # noqa: BLE001 - RuntimeError from CasADi, OSQPException, ValueError: all the solver's
        if backend == "qpoases":
            _forget_conic(qp_data[0].shape[0], qp_data[2].shape[0])
        raise QPFailure("numerical", backend, f"{BACKEND_NAMES[backend]}: {type(error).__name__}: {str(error).strip()[-200:]}") from None


_warm = False


def warm_up() -> None:
    """Load the CasADi qpOASES plugin and OSQP once (20-35 ms on first use), not per request."""
    global _warm
    if _warm:
        return
    solve_small_qp("qpoases", np.eye(1), np.zeros(1), np.ones((1, 1)), np.array([-1.0]), np.array([1.0]))
    solve_small_qp("osqp", np.eye(1), np.zeros(1), np.ones((1, 1)), np.array([1.0]), np.array([2.0]))  # active bound: OSQP polishes quietly
    _warm = True
