"""Plain-text tables of the robot catalogue, for ``planner robots`` (the same content as GET /v1/robots[/{name}]).

catalogue_lines()        # one line per catalogue robot: name, dof, joint types, convention, title
robot_lines("panda")     # title, source, the DH table, the joint limits, the tip frame and its pose at q = 0
"""

from __future__ import annotations

import math

from .catalogue import catalogue_description, catalogue_summaries


def _number(value: float) -> str:
    if value == 0:
        return "0"
    for fraction, text in ((1.0, "pi"), (0.5, "pi/2"), (0.25, "pi/4")):
        for sign in (1, -1):
            if abs(value - sign * fraction * math.pi) < 1e-12:
                return ("-" if sign < 0 else "") + text
    return f"{value:.6g}"


def catalogue_lines() -> list[str]:
    rows = catalogue_summaries()
    width = max(len(r["name"]) for r in rows)
    lines = [f"{'name':<{width}}  {'dof':>3}  {'joints':<8}  {'DH':<8}  {'closed form':<11}  title"]
    for r in rows:
        joints = "".join("R" if t == "revolute" else "P" for t in r["joint_types"])
        lines.append(
            f"{r['name']:<{width}}  {r['dof']:>3}  {joints:<8}  {r['convention']:<8}  {'yes' if r['closed_form'] else 'no':<11}  {r['title']}"
        )
    return lines


def robot_lines(name: str) -> list[str]:
    """InvalidProblem (listing the names) if ``name`` is not in the catalogue."""
    d = catalogue_description(name)
    width = max(5, *(len(j["name"]) for j in d["joints"]))
    convention = d["dh"]["convention"]
    lines = [
        f"{d['name']}: {d['title']}",
        f"source: {d['source']}",
        "",
        f"DH table ({convention}{', Craig' if convention == 'modified' else ''}; q is the joint variable):",
    ]
    lines.append(f"  {'joint':<{width}}  {'type':<9}  {'a [m]':>10}  {'alpha [rad]':>11}  {'d [m]':>10}  {'theta [rad]':>11}")
    for row in d["dh"]["joints"]:
        offset = row.get("offset", 0.0)
        variable = "q" if offset == 0 else f"q + {_number(offset)}"
        theta = variable if row["type"] == "revolute" else _number(row.get("theta", 0.0))
        depth = variable if row["type"] == "prismatic" else _number(row.get("d", 0.0))
        lines.append(f"  {row['name']:<{width}}  {row['type']:<9}  {_number(row['a']):>10}  {_number(row['alpha']):>11}  {depth:>10}  {theta:>11}")
    lines += ["", "Joint limits (rad or m, per s^k; '-' where none is given):"]
    lines.append(f"  {'joint':<{width}}  {'position [min, max]':>22}  {'velocity':>9}  {'acceleration':>12}  {'jerk':>8}")
    for joint in d["joints"]:
        position = joint.get("position", {})
        shown = f"[{_number(position['min']) if 'min' in position else '-inf'}, {_number(position['max']) if 'max' in position else 'inf'}]"
        cells = [_number(joint[key]) if key in joint else "-" for key in ("velocity", "acceleration", "jerk")]
        lines.append(f"  {joint['name']:<{width}}  {shown:>22}  {cells[0]:>9}  {cells[1]:>12}  {cells[2]:>8}")
    pose = d["tip_pose_at_zero"]
    position = ", ".join(_number(row[3]) for row in pose["pose"][:3])
    lines += ["", f"Tip frame: {d['tip_frame']}; at q = [{', '.join(_number(v) for v in pose['q'])}] it is at ({position}) m"]
    lines.append(f"Tasks: {', '.join(d['tasks'])}; closed-form IK: {'yes' if d['closed_form'] else 'no'}")
    lines += ["", "Sources:"] + [f"  {field}: {text}" for field, text in d["sources"].items()]
    return lines
