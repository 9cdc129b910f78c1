"""Output formats: how a response's samples are laid out, and which media types a response is written in.

Two registries, one per extension point, both read by every kind that has samples (plans, the plan items of a
batch, task plans' CSV):

- ``PROFILE_FORMATS`` {``profile_format``: ProfileFormat}: the JSON layout of ``samples`` (``columns``: time,
  position, velocity, acceleration, jerk rows; ``ros2`` and its earlier name ``ros``: trajectory_msgs/msg/
  JointTrajectory points). ``planner.contract`` writes ``samples`` with it; the body's ``profile_format`` Literal is
  its names.
- ``FORMATS`` {``format``: Format(media_type, encode)}: the HTTP answer (``?format=`` or ``Accept``): ``json``, the
  whole response; ``csv``, the column samples as text/csv (``csv_text``). ``api.responses`` negotiates them.

``OutputOptions`` holds the request fields that shape the output only (samples, sample_period, duration_rounding,
basis, profile_format, joint_names), declared once here; ``planner.schema.Problem`` carries them as flat fields
(the wire's names and places) and gives them back as ``problem.output``.
"""

from __future__ import annotations

import unicodedata
from collections.abc import Callable
from dataclasses import dataclass
from typing import Annotated, Any, Literal

import numpy as np
import orjson
from pydantic import AfterValidator, BaseModel, ConfigDict, Field

from .caps import CAPS
from .types import PositiveNumber, StrictInt, rule_error

# ---------- serialization ----------


def orjson_default(value):
    """What orjson does not take directly, for ``orjson.dumps(..., default=orjson_default,
    option=orjson.OPT_SERIALIZE_NUMPY)``: non-contiguous arrays (coefficient slices), numpy scalars."""
    if isinstance(value, np.ndarray):
        return np.ascontiguousarray(value)
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"cannot serialize {type(value).__name__}")


def json_bytes(content: Any) -> bytes:
    """JSON bytes of a response dict holding numpy arrays (float values identical to ``json.dumps``)."""
    return orjson.dumps(content, default=orjson_default, option=orjson.OPT_SERIALIZE_NUMPY)


def default_joint_names(dof: int) -> list[str]:
    """joint_0, joint_1, ...: the names of joints a body does not name."""
    return [f"joint_{j}" for j in range(dof)]


def joint_names(names: list[str] | None, dof: int) -> list[str]:
    """The joints' names: the body's ``joint_names`` (a copy), else joint_0, joint_1, ..."""
    return list(names) if names else default_joint_names(dof)


# ---------- the samples' layout (profile_format) ----------


def column_samples(times: np.ndarray, sampled: np.ndarray, start: float, joint_names: list[str], lists: bool) -> dict:
    """{time (T,), position, velocity, acceleration, jerk (T, dof)}: times [s]; sampled (4, T, dof) position to jerk."""
    if lists:  # the four derivatives in one tolist call
        position, velocity, acceleration, jerk = sampled[:4].tolist()
        return {"time": times.tolist(), "position": position, "velocity": velocity, "acceleration": acceleration, "jerk": jerk}
    return {"time": times, "position": sampled[0], "velocity": sampled[1], "acceleration": sampled[2], "jerk": sampled[3]}


def ros_points(times: np.ndarray, sampled: np.ndarray, start: float, joint_names: list[str], lists: bool = True) -> dict:
    """Samples as trajectory_msgs/msg/JointTrajectory JSON: joint_names and points {positions, velocities,
    accelerations, time_from_start {sec, nanosec}} (builtin_interfaces/msg/Duration: the time from the start
    rounded to the nanosecond, nanosec in [0, 1e9)); always plain lists.

    times: (T,) [s]; sampled: (>=3, T, dof) position, velocity, acceleration at them; start: the motion's start [s]."""
    nanoseconds = np.rint((times - start) * 1e9).astype(np.int64)
    sec, nanosec = np.divmod(nanoseconds, 1_000_000_000)
    position, velocity, acceleration = sampled[0].tolist(), sampled[1].tolist(), sampled[2].tolist()
    sec, nanosec = sec.tolist(), nanosec.tolist()
    return {
        "joint_names": list(joint_names),
        "points": [
            {
                "positions": position[i],
                "velocities": velocity[i],
                "accelerations": acceleration[i],
                "time_from_start": {"sec": sec[i], "nanosec": nanosec[i]},
            }
            for i in range(times.size)
        ],
    }


@dataclass(frozen=True)
class ProfileFormat:
    """One layout of a response's ``samples``. encode: (times (T,) [s], sampled (4, T, dof) position to jerk, start [s],
    joint names, lists) -> the JSON value (lists: plain lists, else numpy arrays where the layout allows);
    columns: the layout is the sample columns, what FORMATS' table formats (csv) read."""

    summary: str
    encode: Callable[[np.ndarray, np.ndarray, float, list[str], bool], Any]
    columns: bool = False


PROFILE_FORMATS: dict[str, ProfileFormat] = {
    "columns": ProfileFormat("samples as time/position/velocity/acceleration/jerk rows", column_samples, columns=True),
    "ros": ProfileFormat("the ros2 points (the earlier name)", ros_points),
    "ros2": ProfileFormat("trajectory_msgs/msg/JointTrajectory JSON (joint_names, points with time_from_start {sec, nanosec})", ros_points),
}
"""{profile_format: its layout}; the body's ``profile_format`` takes these names, in this order."""


# ---------- the answer's media type (format) ----------


def csv_text(samples: dict, joint_names: list[str]) -> str:
    """Column samples of a response (``response(plan)["samples"]`` with profile_format "columns", or its JSON
    parsed back) as CSV: a header ``time [s]`` then ``<joint> position``, ``<joint> velocity``, ``<joint>
    acceleration`` per joint (the body's units, per s and per s^2), one row per sample instant, each number
    its shortest round-trip decimal, the same text as in the JSON (parsing gives back the JSON's floats bit for
    bit), CRLF line ends (RFC 4180). A header cell a spreadsheet would run as a formula (a name starting with =, +,
    -, @, ...) is written with a leading ' (``_csv_field``).
    joint_names: one per joint (the body's, else joint_0, joint_1, ...)."""
    header = ["time [s]"] + [f"{name} {quantity}" for name in joint_names for quantity in ("position", "velocity", "acceleration")]
    time = np.asarray(samples["time"], dtype=float)
    table = np.empty((time.size, 1 + 3 * len(joint_names)))
    table[:, 0] = time
    for k, quantity in enumerate(("position", "velocity", "acceleration")):
        table[:, 1 + k :: 3] = np.asarray(samples[quantity], dtype=float).reshape(time.size, len(joint_names))
    rows = orjson.dumps(table, option=orjson.OPT_SERIALIZE_NUMPY)  # [[...],[...]]: each float's shortest round-trip text, as the JSON's
    return ",".join(_csv_field(name) for name in header) + "\r\n" + rows[2:-2].replace(b"],[", b"\r\n").decode("ascii") + "\r\n"


FORMULA_STARTS = frozenset("=+-@\t\r\n\uff1d\uff0b\uff0d\uff20'")
"""First characters that make a spreadsheet read a cell as a formula (OWASP's CSV injection list: = + - @, tab, CR,
LF, and their full-width forms), and the apostrophe that escapes them: a cell starting with one gets a leading '."""


def _csv_field(text: str) -> str:
    """A header field: prefixed with ' when a spreadsheet would run it as a formula (FORMULA_STARTS; a name
    that starts with ' gets one more, so no two names give one cell), then quoted when it holds a comma, quote
    or line break (RFC 4180)."""
    if text[:1] in FORMULA_STARTS:
        text = "'" + text
    if any(c in text for c in ',"\r\n'):
        return '"' + text.replace('"', '""') + '"'
    return text


@dataclass(frozen=True)
class Format:
    """One media type of an answer. encode: (response dict, joint names (one per joint)) -> the body (bytes or str);
    samples_only: the body is the samples alone, as a table of the sample columns (the response's samples must be in
    a ``columns`` profile format, and a kind without one table of samples has no such form)."""

    media_type: str
    encode: Callable[[dict, list[str]], bytes | str]
    summary: str
    samples_only: bool = False


FORMATS: dict[str, Format] = {
    "json": Format("application/json", lambda response, joint_names: json_bytes(response), "the whole response as JSON"),
    "csv": Format(
        "text/csv; charset=utf-8",
        lambda response, joint_names: csv_text(response["samples"], joint_names),
        "the samples as CSV: time [s], then position, velocity and acceleration per joint",
        samples_only=True,
    ),
}
"""{format: Format}; the first is the default (``?format=`` takes these names; Accept negotiates their media types)."""
DEFAULT_FORMAT = next(iter(FORMATS))


# ---------- the request's output options ----------


UNPRINTABLE_CATEGORIES = frozenset({"Cc", "Cf", "Cs", "Zl", "Zp"})
"""Unicode categories refused in joint names: controls (tab, NUL, CR, LF...), format characters (bidirectional
overrides, zero-width marks), lone surrogates, and the line and paragraph separators (U+2028, U+2029)."""


def _check_joint_names(names: list[str] | None) -> list[str] | None:
    """Each name printable (no control, format or line-separator character) and used once."""
    if names is None:
        return None
    seen: dict[str, int] = {}
    for index, name in enumerate(names):
        bad = next((c for c in name if unicodedata.category(c) in UNPRINTABLE_CATEGORIES), None)
        if bad is not None:
            label = unicodedata.name(bad, "")
            raise rule_error(
                "joint_name_character",
                f"joint_names[{index}] holds the unprintable character U+{ord(bad):04X}{f' ({label})' if label else ''}, "
                "a control, format or line-break character: give names of printable characters (letters, digits, spaces, punctuation)",
            )
        if name in seen:
            raise rule_error(
                "joint_name_repeated",
                f"joint_names[{index}] {name!r} repeats joint_names[{seen[name]}]: a JointTrajectory names each joint once; "
                "give every joint its own name",
            )
        seen[name] = index
    return names


JointNames = Annotated[
    Annotated[list[Annotated[str, Field(min_length=1, max_length=64)]], Field(max_length=CAPS.max_joints)] | None, AfterValidator(_check_joint_names)
]


class OutputOptions(BaseModel):
    """The request fields that shape the output only: the sample instants, the duration's rounding to them, the
    coefficients' basis, the samples' layout and the joints' names. (``planner.schema.Problem`` carries these
    fields flat, at their places on the wire; ``problem.output`` is this view of them.)"""

    model_config = ConfigDict(extra="forbid")
    samples: StrictInt | None = Field(
        None, ge=2, le=CAPS.max_samples, description="Number of evenly spaced sample instants, both ends included (default 101)."
    )
    sample_period: PositiveNumber | None = Field(None, description="Sample every this many seconds instead (the end is always included).")
    duration_rounding: Literal["none", "up_to_period"] = Field(
        "none",
        description="up_to_period (with sample_period): stretch the duration to a whole number of periods by exact uniform time scaling "
        "(after time_scaling 'apply'), so that every sample step is exactly one period; none: keep the duration (the last step may be shorter).",
    )
    basis: Literal["local", "normalized", "absolute"] = Field(
        "local",
        description="Power basis of the returned coefficients: local (t - t_i), normalized ((t - t_i)/h_i) or absolute (t).",
    )
    profile_format: Literal[tuple(PROFILE_FORMATS)] = Field(
        "columns",
        description="columns: samples as time/position/velocity/acceleration/jerk rows; ros2: trajectory_msgs/msg/JointTrajectory JSON "
        "(joint_names, points with time_from_start {sec, nanosec}); ros: the same points (the earlier name).",
    )
    joint_names: JointNames = Field(
        None,
        description="Names of the joints (default joint_0, joint_1, ...), used by profile_format 'ros'/'ros2' and the CSV header; "
        "each used once, printable (no control, format or line-separator character).",
    )

    def names(self, dof: int) -> list[str]:
        """The joints' names: the body's, else joint_0, joint_1, ..."""
        return joint_names(self.joint_names, dof)


OUTPUT_FIELDS = OutputOptions.model_fields
"""{name: FieldInfo} of the output options: the one declaration the request models' flat fields take."""
