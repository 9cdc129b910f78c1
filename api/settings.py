"""Service settings: one object, read once from the environment at import.

Each field can be overridden with ``PLANNER_<FIELD>`` in upper case, e.g. ``PLANNER_MAX_BODY_BYTES=1048576``.
The planning caps (knots, joints, samples, ...) are the library's, ``planner.caps.CAPS`` (same ``PLANNER_``
variables); ``Settings.limits()`` lists both, as shown in the OpenAPI description and at ``GET /v1/limits``.
"""
from __future__ import annotations

import os
from dataclasses import asdict, dataclass, fields

from planner.caps import CAPS, Caps, field_docstrings


def _parse_bool(raw: str) -> bool:
    value = raw.strip().lower()
    if value in ("1", "true", "yes", "on"):
        return True
    if value in ("0", "false", "no", "off"):
        return False
    raise ValueError(f"expected a boolean (1/0, true/false, yes/no, on/off), got {raw!r}")


@dataclass(frozen=True)
class Settings:
    max_body_bytes: int = 32 * 1024 * 1024
    """Largest request body accepted, in bytes; a larger one gets 413."""
    warm_up: bool = True
    """Load the solver plugins at start-up; /healthz answers 200 only after that."""
    title: str = "Trajectory planner"
    """Title shown in /docs and the OpenAPI schema."""
    request_deadline_s: float = 20.0
    """Hard deadline of a request run in a solver worker process (min-time, plots, enforce_limits, large plans); past it the worker is killed and the answer is 503."""
    solver_workers: int = 2
    """Solver worker processes per server process (started at start-up, replaced when killed or dead)."""
    solver_worker_max_tasks: int = 500
    """Requests a solver worker serves before it is replaced by a fresh one (bounds slow memory growth)."""
    inprocess_max_knots_x_joints: int = 5_000
    """Plan requests up to this many knots x joints (and inprocess_max_sample_values) are solved in the server process, without the deadline's process hop."""
    inprocess_max_sample_values: int = 200_000
    """Plan requests up to this many samples x joints run in the server process."""
    cors_origins: str = ""
    """Comma-separated origins allowed by CORS; empty: no CORS headers at all."""

    @classmethod
    def from_environment(cls, environ=os.environ) -> "Settings":
        values = {}
        for f in fields(cls):
            raw = environ.get(f"PLANNER_{f.name.upper()}")
            if raw is None:
                continue
            kind = type(f.default)
            try:
                values[f.name] = _parse_bool(raw) if kind is bool else kind(raw)
            except ValueError as error:
                raise ValueError(f"PLANNER_{f.name.upper()}: {error}") from None
        return cls(**values)

    @property
    def cors_origin_list(self) -> list[str]:
        return [origin.strip() for origin in self.cors_origins.split(",") if origin.strip()]

    def limits(self, caps: Caps = CAPS) -> list[dict]:
        """Every cap and budget in force: [{name, env, value, description}], the service's then the planner's."""
        described = {**field_docstrings(Settings), **Caps.descriptions()}
        rows = []
        service = ("max_body_bytes", "request_deadline_s", "solver_workers", "solver_worker_max_tasks",
                   "inprocess_max_knots_x_joints", "inprocess_max_sample_values")
        for name, value in [*((n, getattr(self, n)) for n in service), *asdict(caps).items()]:
            rows.append({"name": name, "env": f"PLANNER_{name.upper()}", "value": value, "description": described[name]})
        return rows


SETTINGS = Settings.from_environment()
