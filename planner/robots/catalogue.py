"""The robot catalogue: one JSON file per robot in ``planner/robots/catalogue/`` (package data), each with its sources.

    CATALOGUE["panda"]        # metadata: name, title, source, dof, joint_types, closed_form, sources (per number)
    catalogue_robot("panda")  # a Robot (built once per process, then shared: see ``Robot`` on threads)
    robot_from_spec(spec)     # a catalogue name, {"name"}, {"dh": ...} or {"urdf": ..., "tip": ...} -> Robot

A file is ``{"name", "title", "source", "robot": <a DH spec of planner.robots.schema>, "closed_form"?: kind,
"sources": {field: where the number comes from}}``; a closed form is checked against Pinocchio's forward
kinematics when its robot is first built.
"""

from __future__ import annotations

import functools
import json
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


def robot_from_spec(spec: Any) -> Robot:
    """A Robot from any JSON form: a catalogue name, {"name": ...}, {"dh": ..., "base"?, "tool"?} or {"urdf": ..., "tip": ...}."""
    if isinstance(spec, Robot):
        return spec
    parsed = schema.parse_robot_spec(spec)
    if isinstance(parsed, str):
        return catalogue_robot(parsed)
    if isinstance(parsed, schema.CatalogueRobotSpec):
        return catalogue_robot(parsed.name)
    if isinstance(parsed, schema.DHRobotSpec):
        return Robot._build_dh(parsed)
    return Robot._build_urdf(parsed)


def catalogue_summaries() -> list[dict]:
    """GET /v1/robots: per catalogue robot {name, title, source, dof, joint_types, convention, closed_form (bool)}."""
    keys = ("name", "title", "source", "dof", "joint_types", "convention")
    return [{key: entry[key] for key in keys} | {"closed_form": entry["closed_form"] is not None} for entry in CATALOGUE.values()]


def catalogue_description(name: str) -> dict:
    """GET /v1/robots/{name}: ``Robot.describe()`` of the catalogue robot with its title, source and per-field sources."""
    robot = catalogue_robot(name)
    metadata = CATALOGUE[name]
    return {**robot.describe(), "title": metadata["title"], "source": metadata["source"], "sources": metadata["sources"]}
