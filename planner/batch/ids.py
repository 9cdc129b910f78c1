"""The one id rule of every batch (``planner.batch``, ``planner batch``, POST /v1/batch).

An item's id is its own ``id`` (a string of at most MAX_ID_CHARS characters or a 64-bit integer, removed before
planning), else its position (its index in a list, its line number in a file). Ids are unique: ``IdCheck`` refuses
the batch at the first repeat, naming both items.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import orjson

from ..errors import InvalidProblem
from ..messages import bounded_text

MAX_ID_CHARS = 256
"""Longest string ``id``."""
ID_RANGE = 2**63
"""An integer ``id`` is in [-2**63, 2**63)."""


def item_id(default: Any, body: Any) -> tuple[Any, Any, str | None]:
    """(id, the body without its ``id``, a problem with the id or None). ``default`` is the item's index
    (``run_file``: its line number); a body's own ``id`` must be a string or an integer."""
    if not isinstance(body, dict) or "id" not in body:
        return default, body, None
    given = body["id"]
    rest = {key: value for key, value in body.items() if key != "id"}
    if isinstance(given, str) or (isinstance(given, int) and not isinstance(given, bool)):
        return given, rest, None
    return default, rest, f"id must be a string or an integer, got {type(given).__name__}; this item's id is its position, {default!r}"


def line_id(default: Any, line: bytes | str) -> Any:
    """The id an input line's item gets (its ``id``, else ``default``), as ``run_chunk`` will give it."""
    try:
        body = orjson.loads(line)
    except orjson.JSONDecodeError:
        return default
    return item_id(default, body)[0]


def any_item_id(default: Any, body: Any) -> Any:
    """The id of an item given as a body (a dict) or as a JSON line (bytes or str)."""
    return line_id(default, body) if isinstance(body, (bytes, str)) else item_id(default, body)[0]


def id_problem(value: Any) -> str | None:
    """Why ``value`` cannot be an item's own ``id`` (a string of at most MAX_ID_CHARS characters or a 64-bit
    integer), or None."""
    if isinstance(value, bool) or not isinstance(value, (int, str)):
        return f"id must be a string or an integer, got {type(value).__name__}"
    if isinstance(value, int) and not -ID_RANGE <= value < ID_RANGE:
        return f"id must be a 64-bit integer (in [-2**63, 2**63)), got one of {len(str(abs(value)))} digits"
    if isinstance(value, str) and len(value) > MAX_ID_CHARS:
        return f"id must be at most {MAX_ID_CHARS} characters, got {len(value)}"
    return None


class IdCheck:
    """The one id rule of every batch (``planner.batch``, ``planner batch``, POST /v1/batch), applied as the input
    is read: an item's id is its own ``id`` (``id_problem``), else its position (``first`` for the first item: its
    line number in a file, its index in a list); ids are unique, so two items of one id refuse the batch: two equal
    ``id`` values, or an integer ``id`` equal to the position of an item that has none.

    ``problem(position, body)`` -> the reason the item's id is refused (naming both positions), or None; ``name``
    turns a position into its name in messages ("line 3", "items[3]"). Memory: the explicit ids only."""

    def __init__(self, first: int, name: Callable[[int], str]) -> None:
        self.first, self.name = first, name
        self.explicit: dict[Any, int] = {}
        """Each explicit id -> the position of its item."""
        self.not_defaults: set[int] = set()
        """Positions read that do not have their position as id: items with an explicit id, blank lines."""
        self.next = first

    def skip(self, position: int) -> None:
        """A position without an item (a blank line)."""
        self.not_defaults.add(position)
        self.next = position + 1

    def problem(self, position: int, body: Any) -> str | None:
        if isinstance(body, (bytes, str)):
            if (b'"id"' if isinstance(body, bytes) else '"id"') not in body:
                body = None  # no "id" key written plainly: the common case, not parsed
            else:
                try:
                    body = orjson.loads(body)
                except orjson.JSONDecodeError:
                    body = None  # the item's own error (invalid_json), with its position as id
        for skipped in range(self.next, position):  # positions never given (lines the caller skipped)
            self.not_defaults.add(skipped)
        self.next = position + 1
        here = self.name(position)
        if not isinstance(body, dict) or "id" not in body:
            owner = self.explicit.get(position)
            if owner is not None:
                return f"{here} has no id, so its id is its position {position}, which is also the id of {self.name(owner)}; {self._fix()}"
            return None
        given = body["id"]
        reason = id_problem(given)
        if reason is not None:
            return f"{here}: {reason}"
        self.not_defaults.add(position)
        owner = self.explicit.get(given)
        if owner is not None:
            return f"{here} has id {bounded_text(repr(given), 80)}, which is also the id of {self.name(owner)}; {self._fix()}"
        if isinstance(given, int) and self.first <= given < position and given not in self.not_defaults:
            return f"{here} has id {given}, which is also the id of {self.name(given)} (an item without an id has its position as id); {self._fix()}"
        self.explicit[given] = position
        return None

    @staticmethod
    def _fix() -> str:
        return "every item's id must be unique (it is how results are matched to inputs and how --resume skips them): give one of them another id"

    def check(self, position: int, body: Any, loc: tuple, where: str = "") -> None:
        """``problem``, raised as InvalidProblem (type duplicate_id or invalid_id, at ``loc``; ``where``: the input's
        name, put before the message)."""
        reason = self.problem(position, body)
        if reason is not None:
            kind = "duplicate_id" if "also the id of" in reason else "invalid_id"
            reason = f"{where}: {reason}" if where else reason
            raise InvalidProblem(reason, errors=[{"loc": loc, "msg": reason, "type": kind}])
