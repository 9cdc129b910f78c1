"""Service settings: one object, read once from the environment at import.

Each field can be overridden with ``PLANNER_<FIELD>`` in upper case, e.g. ``PLANNER_MAX_BODY_BYTES=1048576``.
The planning caps (knots, joints, samples, ...) are the library's, in ``planner.caps``.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, fields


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


SETTINGS = Settings.from_environment()
