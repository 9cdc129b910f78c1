"""The robot catalogue: one JSON file per robot in ``planner/robots/catalogue/`` (package data), each with its sources.

    CATALOGUE["panda"]        # metadata: name, title, source, dof, joint_types, closed_form, sources (per number)
    catalogue_robot("panda")  # a Robot (built once per process, then shared: see ``Robot`` on threads)
    robot_from_spec(spec)     # a catalogue name, {"name"}, {"dh": ...} or {"urdf": ..., "tip": ...} -> Robot
    robot_cache_info()        # the spec cache's counts: builds per kind, hits, size

A DH or URDF robot is built once per process per content (``spec_key``: the sha256 of its canonical spec) and
kept in a bounded LRU (``ROBOT_CACHE_SIZE``): a body sent a thousand times, or planned and then reported, is
parsed once. In the HTTP server process URDF builds are refused (``planner.robots.urdf_builds_deferred``): untrusted model text
reaches Pinocchio's native parser only in a solver worker.

A file is ``{"name", "title", "source", "robot": <a DH spec of planner.robots.schema>, "closed_form"?: kind,
"sources": {field: where the number comes from}}``; a closed form is checked against Pinocchio's forward
kinematics when its robot is first built.
"""

from __future__ import annotations

import collections
import copy
import functools
import hashlib
import json
import threading
from importlib import resources
from typing import Any

from ..errors import InvalidProblem
from . import closed_form, schema
from .model import Robot

_FOLDER = "catalogue"


def _read() -> dict[str, dict]:
    entries = {}
    for item in sorted(resources.files(__package__).joinpath(_FOLDER).iterdir(), key=lambda p: p.name):
        if item.name.endswith(".json"):
            entry = json.loads(item.read_text(encoding="utf-8"))
            entries[entry["name"]] = entry
    return entries


_ENTRIES = _read()


def _metadata(entry: dict) -> dict:
    joints = entry["robot"]["dh"]["joints"]
    return {
        "name": entry["name"],
        "title": entry["title"],
        "source": entry["source"],
        "dof": len(joints),
        "joint_types": [row["type"] for row in joints],
        "convention": entry["robot"]["dh"].get("convention", "standard"),
        "closed_form": entry.get("closed_form"),
        "sources": entry.get("sources", {}),
    }


CATALOGUE: dict[str, dict] = {name: _metadata(entry) for name, entry in _ENTRIES.items()}
"""Catalogue name -> metadata (name, title, source, dof, joint_types, convention, closed_form, sources)."""


def unknown_robot(name: str) -> InvalidProblem:
    return InvalidProblem(
        f"robot {schema.shown_value(name)} is not in the catalogue: give one of {', '.join(CATALOGUE)} (GET /v1/robots), or a DH table or URDF",
        loc=("robot",),
    )


@functools.cache
def catalogue_robot(name: str) -> Robot:
    """The catalogue robot ``name`` (InvalidProblem listing the names if there is none)."""
    entry = _ENTRIES.get(name) if isinstance(name, str) else None
    if entry is None:
        raise unknown_robot(name)
    spec = schema.parse_robot_spec(entry["robot"])
    kind = entry.get("closed_form")
    robot = Robot._build_dh(spec, source=entry["source"], closed_form=closed_form.CLOSED_FORMS[kind] if kind else None, name=entry["name"])
    if kind:
        closed_form.verify(robot, kind)
    return robot


ROBOT_CACHE_SIZE = 32
"""DH and URDF robots kept per process (least recently used out first); a reduced URDF model has at most the joint cap."""
_CACHE: collections.OrderedDict[str, Robot] = collections.OrderedDict()
_CACHE_LOCK = threading.Lock()
_COUNTS = collections.Counter()


class URDFBuildRefused(RuntimeError):
    """A URDF robot was about to be built where builds are deferred (the HTTP server process): a routing bug, never the input's."""


def spec_key(spec: schema.DHRobotSpec | schema.URDFRobotSpec) -> str:
    """The cache key of a validated DH or URDF spec: sha256 of its canonical JSON (URDF: the text, tip and name; DH: every
    field of the table, base, tool, tip and name)."""
    if isinstance(spec, schema.URDFRobotSpec):
        canonical = json.dumps({"urdf": spec.urdf, "tip": spec.tip, "name": spec.name}, ensure_ascii=False)
    else:
        canonical = spec.model_dump_json()
    return f"{type(spec).__name__}:{hashlib.sha256(canonical.encode('utf-8', 'surrogatepass')).hexdigest()}"


def _cached_build(spec: schema.DHRobotSpec | schema.URDFRobotSpec) -> Robot:
    """The robot of ``spec``, from the cache or built (a failed build is not cached: it raises each time)."""
    key = spec_key(spec)
    with _CACHE_LOCK:
        robot = _CACHE.get(key)
        if robot is not None:
            _CACHE.move_to_end(key)
            _COUNTS["hits"] += 1
    if robot is None:
        kind = "urdf" if isinstance(spec, schema.URDFRobotSpec) else "dh"
        robot = Robot._build_urdf(spec) if kind == "urdf" else Robot._build_dh(spec)
        with _CACHE_LOCK:
            _COUNTS[f"{kind}_builds"] += 1
            _CACHE[key] = robot
            _CACHE.move_to_end(key)
            while len(_CACHE) > ROBOT_CACHE_SIZE:
                _CACHE.popitem(last=False)
    return _own_workspace(robot)


def _own_workspace(robot: Robot) -> Robot:
    """A shallow copy of a shared robot (the same model and limits) with its own Pinocchio ``Data``: one Robot per caller,
    so two threads of the server process never share a workspace (see ``Robot`` on threads)."""
    view = copy.copy(robot)
    view.data = robot.model.createData()
    return view


def robot_cache_info() -> dict[str, int]:
    """{dh_builds, urdf_builds, hits, size, max_size}: this process's robot spec cache (tests, logs)."""
    with _CACHE_LOCK:
        return {
            "dh_builds": _COUNTS["dh_builds"],
            "urdf_builds": _COUNTS["urdf_builds"],
            "hits": _COUNTS["hits"],
            "size": len(_CACHE),
            "max_size": ROBOT_CACHE_SIZE,
        }


def robot_cache_clear() -> None:
    """Empty the cache and zero its counts (tests)."""
    with _CACHE_LOCK:
        _CACHE.clear()
        _COUNTS.clear()


def robot_from_spec(spec: Any) -> Robot:
    """A Robot from any JSON form: a catalogue name, {"name": ...}, {"dh": ..., "base"?, "tool"?} or {"urdf": ..., "tip": ...}.

    DH and URDF robots come from the per-process cache (built on first use), catalogue robots from ``catalogue_robot``;
    each call gets its own Pinocchio workspace on the shared model. Raises InvalidProblem for a bad spec, and
    URDFBuildRefused for a URDF where builds are deferred (``planner.robots.urdf_builds_deferred``)."""
    if isinstance(spec, Robot):
        return spec
    parsed = schema.parse_robot_spec(spec)
    if isinstance(parsed, (str, schema.CatalogueRobotSpec)):
        return _own_workspace(catalogue_robot(parsed if isinstance(parsed, str) else parsed.name))
    if isinstance(parsed, schema.URDFRobotSpec) and schema.urdf_deferred():
        raise URDFBuildRefused("a URDF robot is built in a solver worker only, never in the HTTP server process")
    return _cached_build(parsed)


def catalogue_summaries() -> list[dict]:
    """GET /v1/robots: per catalogue robot {name, title, source, dof, joint_types, convention, closed_form (bool)}."""
    keys = ("name", "title", "source", "dof", "joint_types", "convention")
    return [{key: entry[key] for key in keys} | {"closed_form": entry["closed_form"] is not None} for entry in CATALOGUE.values()]


def catalogue_description(name: str) -> dict:
    """GET /v1/robots/{name}: ``Robot.describe()`` of the catalogue robot with its title, source and per-field sources."""
    robot = catalogue_robot(name)
    metadata = CATALOGUE[name]
    return {**robot.describe(), "title": metadata["title"], "source": metadata["source"], "sources": metadata["sources"]}
