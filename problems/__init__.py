"""The worked-problem library: one JSON file per problem, shipped as package data and read once.

A problem file (``problems/<name>.json``) holds::

    {"name": "seed-001-spline-bounds",            # a slug: lower-case words joined by "-"; equals the file name
     "title": "Cubic spline through 4 timed knots, V = 250, A = 1000",
     "source": "seed 001, Exercise 4",            # where the numbers come from
     "endpoint": "/v1/plan",                      # or "/v1/min-time", "/v1/task-plan"
     "description": "...",                        # optional: what to look at
     "body": {...},                               # the request body, as sent to the endpoint
     "expected": [...]}                           # what the response must reproduce

Each ``expected`` entry names a value of the response by ``path``: keys and list indices joined by dots
(``"peaks.velocity.0.value"``, ``"methods.toppra.duration"``), and one rule:

- ``"value"`` with ``"tolerance"``: |got - value| <= tolerance (absolute). ``value`` may be a list of
  numbers compared element by element (``"breaks"``). The seeds print 4 decimals, so a quoted 308.1115
  gets 5e-5 (and a bit more where the seed rounded an intermediate); the constraints are the truth.
- ``"min"`` and/or ``"max"``: an inclusive range, for numbers that depend on a discretization
  (TOPP-RA's gridpoints) or on an NLP's stopping point.
- ``"equals"``: exact equality, for booleans, strings and integers (``"limits_check.satisfied"``).

An optional ``"note"`` says where the number comes from. Adding a file is how a regression case is added:
``tests/test_problems.py`` runs every file through its endpoint and through the library.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from typing import Any

ENDPOINTS = ("/v1/plan", "/v1/min-time", "/v1/task-plan")
SLUG = re.compile(r"[a-z0-9]+(?:-[a-z0-9]+)*")
MAX_NAME_LENGTH = 80
REQUIRED = ("name", "title", "source", "endpoint", "body", "expected")


class ProblemFileError(ValueError):
    """A problem file breaks the format above (raised at load time, so a bad file fails every test)."""


def is_slug(name: str) -> bool:
    """True for a plain slug: lower-case letters and digits in words joined by single hyphens."""
    return isinstance(name, str) and len(name) <= MAX_NAME_LENGTH and SLUG.fullmatch(name) is not None


@lru_cache(maxsize=1)
def _library() -> dict[str, dict]:
    problems = {}
    for entry in sorted(resources.files(__name__).iterdir(), key=lambda e: e.name.removesuffix(".json")):
        if not entry.name.endswith(".json"):
            continue
        problem = json.loads(entry.read_text(encoding="utf-8"))
        _check_format(entry.name, problem)
        problems[problem["name"]] = problem
    return problems


def _check_format(filename: str, problem: Any) -> None:
    if not isinstance(problem, dict):
        raise ProblemFileError(f"{filename}: a problem file holds one JSON object")
    missing = [k for k in REQUIRED if k not in problem]
    if missing:
        raise ProblemFileError(f"{filename}: missing {', '.join(missing)}")
    if not is_slug(problem["name"]) or f"{problem['name']}.json" != filename:
        raise ProblemFileError(f"{filename}: name {problem['name']!r} must be a slug equal to the file name")
    if problem["endpoint"] not in ENDPOINTS:
        raise ProblemFileError(f"{filename}: endpoint must be one of {ENDPOINTS}")
    if not isinstance(problem["body"], dict) or "method" not in problem["body"]:
        raise ProblemFileError(f"{filename}: body must be an object with a method")
    for i, item in enumerate(problem["expected"]):
        rules = {"value", "min", "max", "equals"} & set(item)
        if "path" not in item or not rules or ("value" in item) != ("tolerance" in item):
            raise ProblemFileError(f"{filename}: expected[{i}] needs a path and value+tolerance, min/max or equals")


def all_problems() -> dict[str, dict]:
    """{name: problem} of every file, sorted by name (read once; treat as read-only)."""
    return _library()


def get(name: str) -> dict | None:
    """The problem called ``name``, or None (also for anything that is not a plain slug)."""
    if not is_slug(name):
        return None
    return _library().get(name)


def body(name: str, drop: tuple[str, ...] = ()) -> dict:
    """A copy of the request body of problem ``name`` (KeyError for an unknown name), without the fields in
    ``drop`` (e.g. ``basis`` or ``joint_names``, which shape only the response): the one source of the worked
    problems' bodies for the tests, the docs' examples and the benchmarks."""
    import copy

    return {k: v for k, v in copy.deepcopy(_library()[name]["body"]).items() if k not in drop}


def summary(problem: dict) -> dict:
    """name, title, method, source, endpoint: one line of the list."""
    return {k: problem["body"]["method"] if k == "method" else problem[k] for k in ("name", "title", "method", "source", "endpoint")}


_MISSING = object()


def lookup(response: Any, path: str) -> Any:
    """The value at a dotted path (keys and list indices) in a response, or a sentinel when absent."""
    value = response
    for part in path.split("."):
        if isinstance(value, dict):
            value = value.get(part, _MISSING)
        elif isinstance(value, list) and part.lstrip("-").isdigit() and -len(value) <= int(part) < len(value):
            value = value[int(part)]
        else:
            return _MISSING
        if value is _MISSING:
            return _MISSING
    return value


@dataclass(frozen=True)
class Check:
    """One ``expected`` entry against a response."""

    path: str
    rule: str
    got: Any
    ok: bool

    def __str__(self) -> str:
        got = "absent" if self.got is _MISSING else _short(self.got)
        return f"{'ok  ' if self.ok else 'FAIL'} {self.path} {self.rule}: got {got}"


def _short(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.10g}"
    if isinstance(value, list):
        return "[" + ", ".join(_short(v) for v in value) + "]"
    return json.dumps(value)


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def check(item: dict, response: Any) -> Check:
    """Apply one expected entry (format in the module docstring) to a response."""
    got = lookup(response, item["path"])
    if "equals" in item:
        return Check(item["path"], f"== {_short(item['equals'])}", got, got is not _MISSING and got == item["equals"])
    if "value" in item:
        want, tol = item["value"], item["tolerance"]
        rule = f"= {_short(want)} ± {tol:g}"
        if isinstance(want, list):
            ok = isinstance(got, list) and len(got) == len(want) and all(_number(g) and abs(g - w) <= tol for g, w in zip(got, want))
        else:
            ok = _number(got) and abs(got - want) <= tol
        return Check(item["path"], rule, got, ok)
    low, high = item.get("min", -math.inf), item.get("max", math.inf)
    rule = f"in [{_short(low) if 'min' in item else '-inf'}, {_short(high) if 'max' in item else 'inf'}]"
    return Check(item["path"], rule, got, _number(got) and low <= got <= high)


def check_all(problem: dict, response: Any) -> list[Check]:
    """Every expected entry of a problem against a response."""
    return [check(item, response) for item in problem["expected"]]
