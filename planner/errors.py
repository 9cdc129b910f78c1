"""Typed errors of the planning library.

Every failure a caller can cause or meet is one of these; the HTTP layer maps them to status codes in one
place (`api/errors.py`). Each error carries a list of ``{"loc", "msg", "type"}`` entries in the same shape
as pydantic's, so the service can answer with FastAPI's ``detail`` list; an entry may carry more keys
(``solver_status``: a QP solver's own words, kept beside the plain message).
"""

from __future__ import annotations


class PlannerError(Exception):
    """Base class. ``errors`` is a list of {"loc": tuple, "msg": str, "type": str, ...}.

    details: extra keys of the single error entry made from message and loc (e.g. {"solver_status": ...})."""

    kind = "planner_error"

    def __init__(self, message: str, *, loc: tuple = (), errors: list[dict] | None = None, details: dict | None = None):
        super().__init__(message)
        self.message = message
        self.errors = errors if errors is not None else [{"loc": tuple(loc), "msg": message, "type": self.kind, **(details or {})}]


class InvalidProblem(PlannerError):
    """The request breaks a rule (type, count, ordering, cap). The message names the field and the rule."""

    kind = "invalid_problem"


class InfeasibleProblem(PlannerError):
    """The problem is well formed but no motion satisfies all of its constraints (e.g. limits)."""

    kind = "infeasible"


class ShapeNotSupported(PlannerError):
    """The motion may exist, but the closed-form profile shapes built here do not cover it (e.g. a double-S
    profile of exactly a given duration that needs another shape). Not a proof of infeasibility: the message
    says what to change (another duration, synchronization, boundary velocities)."""

    kind = "shape_not_supported"


class SolverFailure(PlannerError):
    """A numerical backend failed (singular system, non-finite result, solver status not optimal)."""

    kind = "solver_failure"


class SolverTimeout(PlannerError):
    """A solver ran out of its wall-time budget."""

    kind = "solver_timeout"


class Unreachable(InfeasibleProblem):
    """Inverse kinematics found no configuration reaching a target pose (within the joint position limits).

    The single error entry names the sample (``index``, and ``time`` when known), the target and the residual."""

    kind = "unreachable"


class InputCrashedSolver(InvalidProblem):
    """The input made the solver process die, twice, on two fresh workers (a native library crashed or the process
    was killed while solving it, e.g. out of memory): a deterministic failure of this input, not a reason to retry.
    The message says to check the robot model and the problem's size."""

    kind = "input_crashed_solver"


# --- the service's solver pool (api.pool): every one a SolverTimeout, answered 503 with Retry-After ---


class WorkerUnavailable(SolverTimeout):
    """No solver worker could serve the request: the deadline passed waiting for one, or it died. 503."""

    kind = "worker_unavailable"


class SolverQueueFull(WorkerUnavailable):
    """Every solver worker is busy and the queue of waiting requests is full. 503 at once."""

    kind = "solver_queue_full"


class RequestDeadlineExceeded(SolverTimeout):
    """The request ran past its hard deadline; its worker was killed. 503."""

    kind = "request_deadline"


class ServiceStarting(WorkerUnavailable):
    """The server process is still warming up (compiled kernels, solver workers) and its request's deadline passed waiting. 503."""

    kind = "service_starting"


class RequestCancelled(WorkerUnavailable):
    """The client went away; its task was dropped from the queue or its worker killed."""

    kind = "request_cancelled"


# --- batches (planner.batch, POST /v1/batch) ---


class KindUnavailable(InvalidProblem):
    """A batch's ``kind`` is not one of the batchable kinds (planner.kinds.KINDS)."""

    kind = "kind_unavailable"


class InvalidJSON(InvalidProblem):
    """An input line of a file batch that is not JSON."""

    kind = "invalid_json"


class ClusterUnavailable(SolverTimeout):
    """No Dask cluster to run on: the scheduler cannot be reached, or it has no worker. 503 in the service."""

    kind = "cluster_unavailable"
