"""Service settings: one object, read once from the environment at import.

Each field is read from ``PLANNER_<FIELD>`` in upper case, e.g. ``PLANNER_MAX_BODY_BYTES=1048576`` (pydantic-settings;
the rules are the fields' bounds, and a bad value fails with a message naming the variable).
The planning caps (knots, joints, samples, ...) are the library's, ``planner.caps.CAPS`` (same ``PLANNER_``
variables); ``Settings.limits()`` lists both, as shown in the OpenAPI description and at ``GET /v1/limits``.
"""

from __future__ import annotations

from pydantic import Field, model_validator

from planner.caps import CAPS, Caps, EnvironmentSettings, env_name

QUEUE_PER_WORKER = 8
"""Default solver_queue_size per solver worker: 16 clients on the default 2 workers all wait their turn (none is
refused), while the queue still bounds the parsed bodies held in memory and a flood gets its 503 at once."""
DEADLINE_BOUND_CAPS = ("max_optimized_durations_wall_time_s",)
"""Planner caps on a computation's wall time that must stay below the request deadline (see ``Settings.effective_caps``)."""
DEADLINE_BOUND_NOTE = " Kept below the request deadline, less the answer's margin: a request may ask for more and gets its best answer by then."
"""Added to the description of each DEADLINE_BOUND_CAPS cap in ``Settings.limits()``."""
SERVICE_LIMITS = (
    "max_body_bytes",
    "request_deadline_s",
    "solver_workers",
    "solver_queue_size",
    "solver_worker_max_tasks",
    "inprocess_max_knots_x_joints",
    "inprocess_max_sample_values",
    "inprocess_max_robot_samples",
    "max_connections",
    "timeout_request_head_s",
    "timeout_keep_alive_s",
    "max_header_bytes",
    "backlog",
    "max_batch_items",
)
"""The settings ``Settings.limits()`` lists, in its order (before the planner's caps)."""


class Settings(EnvironmentSettings):
    max_body_bytes: int = Field(32 * 1024 * 1024, description="Largest request body accepted, in bytes; a larger one gets 413.")
    warm_up: bool = Field(True, description="Load the solver plugins at start-up; /healthz answers 200 only after that.")
    title: str = Field("Trajectory planner", description="Title shown in /docs and the OpenAPI schema.")
    request_deadline_s: float = Field(
        20.0,
        gt=0,
        description="Hard deadline of a request run in a solver worker process (min-time, plots, enforce_limits, large plans); "
        "past it the worker is killed and the answer is 503.",
    )
    solver_workers: int = Field(
        2, ge=1, description="Solver worker processes per server process (started at start-up, replaced when killed or dead)."
    )
    solver_queue_size: int = Field(
        -1, ge=-1, description="Worker-bound requests that may wait for a busy solver worker; one more gets 503 at once (-1: 8 per solver worker)."
    )
    solver_worker_max_tasks: int = Field(
        500, ge=1, description="Requests a solver worker serves before it is replaced by a fresh one (bounds slow memory growth)."
    )
    solver_worker_nice: int = Field(
        5,
        ge=0,
        le=19,
        description="CPU niceness of the solver workers (0-19): the server process answers cheap plans first when the workers "
        "keep every core busy; 0 on a host shared with other services.",
    )
    inprocess_max_knots_x_joints: int = Field(
        5_000,
        description="Plan requests up to this many knots x joints (and inprocess_max_sample_values) are solved in the server process, "
        "without the deadline's process hop.",
    )
    inprocess_max_sample_values: int = Field(200_000, description="Plan requests up to this many samples x joints run in the server process.")
    inprocess_max_robot_samples: int = Field(
        500,
        ge=0,
        description="Plan requests with a catalogue or DH robot run in the server process up to this many sample instants: each one "
        "costs a forward kinematics, a Jacobian and its SVD (about 0.05-0.1 ms); more go to a solver worker. A URDF robot always does.",
    )
    cors_origins: str = Field("", description="Comma-separated origins allowed by CORS; empty: no CORS headers at all.")
    max_connections: int = Field(
        1000,
        ge=1,
        description="Open HTTP connections per server process; past it the oldest idle one is closed (or the new one, when all "
        "are busy). Kept below the open-file limit.",
    )
    timeout_request_head_s: float = Field(
        10.0,
        gt=0,
        description="A connection that has not sent a complete request line and headers this long after it opened (or after its "
        "last response) is closed.",
    )
    timeout_keep_alive_s: float = Field(5.0, gt=0, description="An idle keep-alive connection is closed this long after its last response.")
    max_header_bytes: int = Field(
        16 * 1024, ge=1024, description="Largest request line plus headers accepted, in bytes (h11's incomplete-event limit); a larger head gets 400."
    )
    backlog: int = Field(1024, ge=1, description="Connections the kernel queues before the server accepts them (listen backlog).")
    max_batch_items: int = Field(
        1_000, ge=1, description="Bodies accepted in one POST /v1/batch; more get 422 (bigger jobs: the `planner batch` command line)."
    )
    dask_scheduler: str = Field(
        "",
        description="Address of a Dask scheduler (e.g. tcp://scheduler:8786) that runs POST /v1/batch; empty: the solver workers run it.",
    )

    @model_validator(mode="after")
    def _queue_per_worker(self) -> Settings:
        """solver_queue_size -1 is QUEUE_PER_WORKER per solver worker."""
        if self.solver_queue_size == -1:
            self.__dict__["solver_queue_size"] = QUEUE_PER_WORKER * self.solver_workers  # frozen: set once, while validating
        return self

    @property
    def cors_origin_list(self) -> list[str]:
        return [origin.strip() for origin in self.cors_origins.split(",") if origin.strip()]

    def effective_caps(self, caps: Caps = CAPS) -> tuple[Caps, list[str]]:
        """``caps`` with each wall-time cap of DEADLINE_BOUND_CAPS clamped below the request deadline, and a note per clamp.

        A worker task is given the time left before the deadline, less a margin (``api.pool.budget_margin_s``);
        a cap above that could never be reached, so the cap in force is the smaller of the two, and the
        computation returns its best answer by then instead of being killed at the deadline."""
        from api.pool import budget_margin_s

        bound = self.request_deadline_s - budget_margin_s(self.request_deadline_s)
        clamped, notes = {}, []
        for name in DEADLINE_BOUND_CAPS:
            value = getattr(caps, name)
            if value > bound:
                clamped[name] = bound
                notes.append(
                    f"{env_name(name)}={value:g} is not below the request deadline of {self.request_deadline_s:g} s "
                    f"(PLANNER_REQUEST_DEADLINE_S): {bound:g} s is in force"
                )
        return caps.model_copy(update=clamped), notes

    def limits(self, caps: Caps = CAPS) -> list[dict]:
        """Every cap and budget in force: [{name, env, value, description}], the service's then the planner's."""
        described = {**Settings.descriptions(), **Caps.descriptions()}
        for name in DEADLINE_BOUND_CAPS:
            described[name] += DEADLINE_BOUND_NOTE
        in_force, _ = self.effective_caps(caps)
        values = [*((name, getattr(self, name)) for name in SERVICE_LIMITS), *in_force.model_dump().items()]
        return [{"name": name, "env": env_name(name), "value": value, "description": described[name]} for name, value in values]


SETTINGS = Settings()
