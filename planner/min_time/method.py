"""What a minimum-time method is: a record in the registry (``planner.min_time.methods.METHODS``).

A method is one file that declares ``METHOD = MinTimeMethod(name, run, Options=..., ...)``; ``run(context)``
gets a ``MethodContext`` (the request, the planned trajectory, the shared units, the uniformly scaled
baseline, the time left) and returns a ``MethodResult``: its response entry and its profile. Failures may
be raised (typed planner errors, or a peer's own exceptions): the comparison reports them as ``failed``
and the other methods still answer. The request schema (a ``methods`` list, one options field per method),
the OpenAPI docs and the CLI's table all read the registry.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from pydantic import BaseModel

from ..trajectory import PiecewisePolynomial
from .normalization import Normalization


@dataclass(frozen=True)
class MethodContext:
    """What a method works from.

    request: the validated min-time request (a plan body with limits and the methods' options);
    trajectory: the planned motion; normalization: the exact power-of-two units every method shares
    (planner.min_time.normalization); baseline: the uniformly scaled plan (feasible, the starting point of
    the methods that need one), or None when uniform scaling is not ok; deadline: time.perf_counter()
    instant by which the comparison must end, or None."""

    request: Any
    trajectory: PiecewisePolynomial
    normalization: Normalization | None
    baseline: PiecewisePolynomial | None = None
    deadline: float | None = None

    def options(self, method: MinTimeMethod) -> BaseModel | None:
        """The request's options for a method (its field named after it), or None when it has none."""
        return getattr(self.request, method.name) if method.Options is not None else None

    def remaining_s(self) -> float | None:
        """Seconds left of the request's budget, None without a budget."""
        return None if self.deadline is None else self.deadline - time.perf_counter()


@dataclass
class MethodResult:
    """entry: the method's response entry, with ``status`` ("ok" | "failed" | "not_applicable") and, when ok,
    ``duration`` [s]; profile: the method's motion on the plan's clock, callable as profile(t (T,), order)
    -> (T, dof) (a PiecewisePolynomial where the method's output is rebuilt exactly), or None."""

    entry: dict
    profile: Callable | None = None


@dataclass(frozen=True)
class MinTimeMethod:
    """One minimum-time method.

    name: its key in ``methods`` and in the response; run: context -> MethodResult; summary: one line for the
    docs; Options: the pydantic model of its options (the request field named ``name``), or None;
    same_path: it keeps the planned geometric path (the along-path question); anytime: it uses whatever is
    left of the request's budget, so it runs after the others; through_knots: context -> whether its motion
    passes through the planned knots; details: entry -> short strings for the CLI's table; colour and line_style:
    its curve in the plots (a matplotlib colour and line style); along_path: (path, limits, options) -> MethodResult,
    the method's answer for a path given as geometry alone (a PiecewisePolynomial q(s) whose parameter s is no
    time, e.g. a task path's joint spline), from rest to rest under ``limits`` ({quantity: (dof,)}, finite) with
    its ``Options`` (None when it has none); None: it cannot keep a path given that way (a task-space minimum
    time then reports it not_applicable)."""

    name: str
    run: Callable[[MethodContext], MethodResult]
    summary: str
    Options: type[BaseModel] | None = None
    same_path: bool = False
    anytime: bool = False
    through_knots: Callable[[MethodContext], bool] = field(default=lambda context: True)
    details: Callable[[dict], list[str]] = field(default=lambda entry: [])
    colour: str = "black"
    line_style: str = "-"
    along_path: Callable[[PiecewisePolynomial, dict, BaseModel | None], MethodResult] | None = None
