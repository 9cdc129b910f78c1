"""README.md against the code: its examples run, its shown values are reproduced, its tables match the models.

- Every ```python block runs, in order, in one shared namespace, from the repository root. A line
  ``EXPRESSION  # -> VALUE`` is a checked example: VALUE is a Python literal (arrays shown as lists), each
  number rounded to its last shown digit (an integer is exact), or else the ``str`` of the result.
- The field tables (marked ``<!-- fields: NAME -->``) list exactly the request models' fields, with their
  defaults: each family's own table plus the common table give ``request_model.model_fields`` minus
  ``method``; the min-time table gives the fields a min-time request adds, its method options dotted.
- The caps table lists exactly ``Settings().limits()``, in its order, with the defaults; the settings table
  every other ``PLANNER_*`` variable (service settings and ``planner serve``'s options).
- The shown 422 is what the service answers to the shown request; every curl body is valid for its endpoint;
  every worked problem and relative link named exists; no issue numbers, no paths outside the repository.
"""

from __future__ import annotations

import ast
import io
import json
import math
import os
import re
import shlex
import tokenize
from pathlib import Path

import numpy as np
import pytest
from pydantic import BaseModel
from pydantic_core import PydanticUndefined

import planner
import problems
from api.cli import ServeOptions
from api.settings import SERVICE_LIMITS, Settings
from planner.caps import Caps, env_name
from planner.min_time.methods import METHODS
from planner.min_time.schema import MIN_TIME_FIELDS, MIN_TIME_MODELS, parse_min_time
from planner.schema import Problem

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCUMENTS = [README, ROOT / "bench" / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
BLOCK = re.compile(r"^```(?P<lang>\w*)\n(?P<body>.*?)^```$", re.M | re.S)
CHECKED = re.compile(r"^(?P<indent>\s*)(?P<code>\S.*?)\s+# -> (?P<expected>.+)$")


def text() -> str:
    return README.read_text(encoding="utf-8")


def blocks(source: str, lang: str) -> list[tuple[int, str]]:
    """(first line number, body) of every fenced block of that language."""
    return [(source.count("\n", 0, m.start()) + 2, m["body"]) for m in BLOCK.finditer(source) if m["lang"] == lang]


# ---------- checked examples ----------


def _number_tolerances(expected: str) -> list[float]:
    """Half a unit of the last shown digit of each number in a literal, in order (0 for an integer)."""
    tolerances = []
    for token in tokenize.generate_tokens(io.StringIO(expected).readline):
        if token.type == tokenize.NUMBER:
            mantissa, _, exponent = token.string.lower().partition("e")
            decimals = len(mantissa.partition(".")[2]) if "." in mantissa else None
            if decimals is None:
                tolerances.append(0.0)
            else:
                tolerances.append(0.5 * 10.0 ** (int(exponent or 0) - decimals))
    return tolerances


def _plain(value):
    """numpy arrays and scalars, tuples: as lists and Python numbers."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return value


def _matches(value, expected, tolerances: list[float]) -> bool:
    """value against an expected literal; tolerances are consumed in the literal's order of numbers."""
    if isinstance(expected, bool) or expected is None or isinstance(expected, str):
        return value == expected
    if isinstance(expected, (int, float)):
        tolerance = tolerances.pop(0)
        if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
            return False
        return abs(value - expected) <= tolerance + 1e-9 * max(1.0, abs(expected))
    if isinstance(expected, (list, tuple)):
        if not isinstance(value, list) or len(value) != len(expected):
            return False
        return all([_matches(v, e, tolerances) for v, e in zip(value, expected)])  # a list: every tolerance consumed, in order
    if isinstance(expected, dict):
        if not isinstance(value, dict) or set(value) != set(expected):
            return False
        return all([_matches(value[k], e, tolerances) for k, e in expected.items()])
    raise AssertionError(f"unsupported literal {expected!r}")


def check_shown(code: str, value, expected: str) -> None:
    """The README's ``code  # -> expected``: value matches the literal (or its str the text)."""
    try:
        literal = ast.literal_eval(expected)
    except (ValueError, SyntaxError):
        assert str(value) == expected, f"README: {code} gives {value}, the README shows {expected}"
        return
    assert _matches(_plain(value), literal, _number_tolerances(expected)), f"README: {code} gives {_plain(value)!r}, the README shows {expected}"


def with_checks(body: str, where: str) -> str:
    """A block's source with every ``EXPRESSION  # -> VALUE`` line turned into a check_shown call."""
    lines = []
    for number, line in enumerate(body.splitlines(), 1):
        match = CHECKED.match(line)
        if match is None:
            lines.append(line)
            continue
        code = match["code"]
        try:
            ast.parse(code, mode="eval")
        except SyntaxError:
            raise AssertionError(f"{where}, line {number}: '# ->' follows something that is not an expression: {code}") from None
        lines.append(f"{match['indent']}__check_shown({code!r}, ({code}), {match['expected']!r})")
    return "\n".join(lines) + "\n"


def test_python_examples_run_and_show_what_they_compute(monkeypatch):
    monkeypatch.chdir(ROOT)
    namespace = {"__name__": "__main__", "__check_shown": check_shown}  # as a script: a block's `if __name__ == "__main__":` runs
    python = blocks(text(), "python")
    assert len(python) >= 6, "the README's Python examples were not found"
    shown = 0
    for line, body in python:
        where = f"README.md, the python block at line {line}"
        source = with_checks(body, where)
        shown += source.count("__check_shown(")
        exec(compile(source, where, "exec"), namespace)  # noqa: S102 (the README's own examples)
    assert shown >= 20, f"only {shown} checked values in the README's examples"


def test_the_checker_catches_a_wrong_value():
    """A checked line whose value differs from the shown one fails (the mechanism the examples rely on)."""
    check_shown("x", 1.23244, "1.2324")
    check_shown("x", np.array([[0.65625]]), "[[0.6562]]")
    with pytest.raises(AssertionError):
        check_shown("x", 1.2326, "1.2324")
    with pytest.raises(AssertionError):
        check_shown("x", 90.3, "90")
    with pytest.raises(AssertionError):
        check_shown("x", [1.0, 2.0], "[1.0, 2.0, 3.0]")
    with pytest.raises(AssertionError):
        check_shown("x", "ruckig", "'toppra'")


# ---------- tables ----------


def default_text(info) -> str:
    """A field's default as the tables show it: required, — (absent), or its JSON value (numbers as written)."""
    if info.is_required():
        return "required"
    value = info.get_default(call_default_factory=True)
    if value is None or value is PydanticUndefined:
        return "—"
    if isinstance(value, BaseModel):
        return "{}"
    if isinstance(value, float) and value.is_integer() and abs(value) < 1e6:
        return str(int(value))
    if isinstance(value, float):  # 1e-09 -> 1e-9, 1e+09 -> 1e9
        return re.sub(r"e([+-])0*(\d)", lambda m: f"e{'-' if m[1] == '-' else ''}{m[2]}", f"{value:g}")
    return json.dumps(value)


def marked_table(source: str, marker: str) -> list[list[str]]:
    """The cells of the table right after ``<!-- marker -->`` (header and separator rows left out)."""
    tag = f"<!-- {marker} -->"
    assert source.count(tag) == 1, f"README needs exactly one {tag}"
    rows = []
    for line in source.split(tag, 1)[1].lstrip("\n").splitlines():
        if not line.startswith("|"):
            break
        rows.append([cell.strip() for cell in re.split(r"(?<!\\)\|", line.strip())[1:-1]])
    assert len(rows) > 2, f"no table after {tag}"
    return rows[2:]


def names_and_defaults(rows: list[list[str]]) -> dict[str, str]:
    table = {}
    for row in rows:
        name = row[0].strip("`")
        assert name not in table, f"{name} is listed twice"
        table[name] = row[2].strip("`")
    return table


def test_every_field_table_lists_exactly_the_model_fields_with_their_defaults():
    source = text()
    common = names_and_defaults(marked_table(source, "fields: common"))
    assert common == {name: default_text(info) for name, info in Problem.model_fields.items()}
    for name, family in planner.FAMILIES.items():
        own = names_and_defaults(marked_table(source, f"fields: {name}"))
        fields = {f: default_text(info) for f, info in family.request_model.model_fields.items() if f != "method"}
        assert not set(own) & set(common), f"{name}: the common fields belong in the common table only"
        assert {**own, **common} == fields, f"README's {name} table does not match {family.request_model.__name__}"
    assert re.findall(r"<!-- fields: (\w+) -->", source) == ["common", *planner.FAMILIES, "min_time"], "one table per family"


def test_the_min_time_table_lists_every_field_and_method_option():
    table = names_and_defaults(marked_table(text(), "fields: min_time"))
    expected = {}
    model = next(iter(MIN_TIME_MODELS.values()))  # every family's min-time model adds the same fields
    for name in MIN_TIME_FIELDS:
        method = METHODS.get(name)
        if method is not None and method.Options is not None:
            expected.update({f"{name}.{option}": default_text(info) for option, info in method.Options.model_fields.items()})
        else:
            expected[name] = default_text(model.model_fields[name])
    assert table == expected


def test_the_caps_table_is_settings_limits():
    rows = marked_table(text(), "caps")
    limits = Settings().limits()
    assert [row[0].strip("`") for row in rows] == [entry["env"] for entry in limits]
    fields = {**Settings.model_fields, **Caps.model_fields}
    assert {row[0].strip("`"): row[1].strip("`") for row in rows} == {e["env"]: default_text(fields[e["name"]]) for e in limits}


def test_the_settings_table_lists_every_other_variable():
    rows = marked_table(text(), "settings")
    fields = {**ServeOptions.model_fields, **{n: info for n, info in Settings.model_fields.items() if n not in SERVICE_LIMITS}}
    expected = {env_name(name): default_text(info) for name, info in fields.items()}
    assert {row[0].strip("`"): row[1].strip("`") for row in rows} == expected


# ---------- HTTP examples ----------


def curl_commands(source: str) -> list[list[str]]:
    commands = []
    for _, body in blocks(source, "sh"):
        for command in body.replace("\\\n", " ").splitlines():
            command = command.split(" #", 1)[0].strip()
            if command.startswith("curl "):
                commands.append(shlex.split(command))
    return commands


ERROR_EXAMPLE = "<!-- error example -->"
"""Marks the README's failing request (the next sh block) and the 422 it gets (the json block after it)."""


def test_every_curl_body_is_valid_for_its_endpoint():
    assert text().count(ERROR_EXAMPLE) == 1, f"README needs exactly one {ERROR_EXAMPLE}"
    before, after = text().split(ERROR_EXAMPLE, 1)
    error_block = BLOCK.search(after)
    source = before + after[error_block.end() :]  # the failing request is the 422 example's
    posted = 0
    for words in curl_commands(source):
        if "-d" not in words:
            continue
        url = next(w for w in words if w.startswith("http"))
        body = json.loads(words[words.index("-d") + 1])
        if "/v1/min-time" in url or "kind=min-time" in url:
            parse_min_time(body)
        else:
            planner.parse_problem(body)
        posted += 1
    assert posted >= 2


def test_the_shown_422_is_what_the_service_answers():
    from fastapi.testclient import TestClient

    from api.app import app

    source = text()
    assert source.count(ERROR_EXAMPLE) == 1
    after = source.split(ERROR_EXAMPLE, 1)[1]
    request = next(words for words in curl_commands(after) if "-d" in words)
    shown = json.loads(blocks(after, "json")[0][1])
    client = TestClient(app)  # validation only: no lifespan, no solver workers
    response = client.post("/v1/plan", content=request[request.index("-d") + 1], headers={"content-type": "application/json"})
    assert response.status_code == 422
    assert response.json() == shown


# ---------- names, links, wording ----------


def test_named_problems_and_links_exist():
    source = text()
    known = set(problems.all_problems())
    for name in set(re.findall(r"\b((?:min-time-)?seed-\d{3}[a-z0-9-]*|panda-pick-and-place)\b", source)):
        if not name.endswith("-"):
            assert name in known or (ROOT / "problems" / f"{name}.json").exists(), f"README names {name}, which is not a worked problem"
    for path in re.findall(r"problems/[\w.-]+\.json", source):
        assert (ROOT / path).exists(), path
    for document in DOCUMENTS:
        for target in re.findall(r"\]\(([^)#:]+)(?:#[^)]*)?\)", document.read_text(encoding="utf-8")):
            assert (document.parent / target).exists(), f"{document.relative_to(ROOT)} links to {target}, which does not exist"


@pytest.mark.parametrize("document", DOCUMENTS, ids=lambda p: os.path.relpath(p, ROOT))
def test_no_issue_numbers_or_outside_paths(document):
    words = document.read_text(encoding="utf-8")
    assert "../shared" not in words
    assert not re.search(r"[Ii]ssue \d+", words)
    assert "contract v1" not in words.lower()
