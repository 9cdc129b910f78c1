"""The README and docs/*.md against the code: their examples run, their shown values are reproduced, their tables
match the code's registries, their commands are run as written.

- Every ```python block of a page runs, in order, in one namespace per page, in a directory holding the page's
  files (a fenced block after ``<!-- file: NAME -->`` is saved as NAME). A line ``EXPRESSION  # -> VALUE`` is a
  checked example: VALUE is a Python literal (arrays shown as lists), each number rounded to its last shown digit
  (an integer is exact), or else the ``str`` of the result.
- The field tables (marked ``<!-- fields: NAME -->``, each in one page) list exactly the request models' fields,
  with their defaults: each family's own table plus the common table give ``request_model.model_fields`` minus
  ``method``; the min-time table gives the fields a min-time request adds, its method options dotted; the DH row
  and task-plan tables the robot and task-plan models'.
- The caps table lists exactly ``Settings().limits()``, in its order, with the defaults; the settings table
  every other ``PLANNER_*`` variable (service settings and ``planner serve``'s options). The endpoints table lists
  the OpenAPI paths, the min-time page the methods of ``planner.min_time``'s registry, the families page each
  family's named constructor with its positional arguments.
- Every command of an ```sh block is run as written against a live ``planner serve`` (curl: the URL's host and
  port are the live server's; the shown 422 is what it answers), or in a directory like the repository's
  (``.venv/bin/planner``), or is one of the few that cannot run here, each with the test that covers it.
- Every worked problem, relative link (with its heading), repository path and ``planner.*`` or ``api.*`` name named
  exists; no issue numbers,
  no paths outside the repository.
"""

from __future__ import annotations

import ast
import importlib
import io
import json
import math
import os
import re
import shlex
import shutil
import subprocess
import sys
import tokenize
from pathlib import Path

import httpx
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
from planner.robots.schema import DHJoint
from planner.schema import Problem
from planner.task.schema import TaskPlanRequest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCUMENTS = [README, ROOT / "bench" / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
NOT_RUN = {ROOT / "bench" / "README.md": "benchmark commands (minutes each; bench/ runs them)", ROOT / "docs" / "batch.md": "sketches of a cluster"}
"""Pages whose examples are not run, and why; every other page's examples are (docs/batch.md's calls are the README's)."""
RUN = [document for document in DOCUMENTS if document not in NOT_RUN]
BLOCK = re.compile(r"^```(?P<lang>\w*)\n(?P<body>.*?)^```$", re.M | re.S)
CHECKED = re.compile(r"^(?P<indent>\s*)(?P<code>\S.*?)\s+# -> (?P<expected>.+)$")
FILE_MARK = re.compile(r"^<!-- file: (?P<name>[\w.-]+) -->\n```\w*\n(?P<body>.*?)^```$", re.M | re.S)
SHOWN_HOSTS = ("http://127.0.0.1:8000", "http://localhost:8000")
"""Where the pages' curl commands point: the service as the README's first command starts it."""


def text() -> str:
    return README.read_text(encoding="utf-8")


def page(name: str) -> str:
    return (ROOT / "docs" / name).read_text(encoding="utf-8")


def where(document: Path) -> str:
    return os.path.relpath(document, ROOT)


def blocks(source: str, lang: str) -> list[tuple[int, str]]:
    """(first line number, body) of every fenced block of that language."""
    return [(source.count("\n", 0, m.start()) + 2, m["body"]) for m in BLOCK.finditer(source) if m["lang"] == lang]


def page_files(source: str) -> dict[str, str]:
    """The files a page tells its reader to save: NAME -> the block after ``<!-- file: NAME -->``."""
    return {m["name"]: m["body"] for m in FILE_MARK.finditer(source)}


def write_page_files(document: Path, directory: Path) -> None:
    for name, body in page_files(document.read_text(encoding="utf-8")).items():
        (directory / name).write_text(body, encoding="utf-8")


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
    """A page's ``code  # -> expected``: value matches the literal (or its str the text)."""
    try:
        literal = ast.literal_eval(expected)
    except (ValueError, SyntaxError):
        assert str(value) == expected, f"{code} gives {value}, the page shows {expected}"
        return
    assert _matches(_plain(value), literal, _number_tolerances(expected)), f"{code} gives {_plain(value)!r}, the page shows {expected}"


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


def test_python_examples_run_and_show_what_they_compute(monkeypatch, tmp_path):
    shown = {}
    for document in RUN:
        python = blocks(document.read_text(encoding="utf-8"), "python")
        if not python:
            continue
        directory = tmp_path / document.stem
        directory.mkdir()
        write_page_files(document, directory)
        monkeypatch.chdir(directory)
        namespace = {"__name__": "__main__", "__check_shown": check_shown}  # as a script: a block's `if __name__ == "__main__":` runs
        shown[where(document)] = 0
        for line, body in python:
            label = f"{where(document)}, the python block at line {line}"
            source = with_checks(body, label)
            shown[where(document)] += source.count("__check_shown(")
            exec(compile(source, label, "exec"), namespace)  # noqa: S102 (the pages' own examples)
    assert shown.get("README.md", 0) >= 5 and shown.get(os.path.join("docs", "families.md"), 0) >= 20, shown
    assert all(count >= 2 for count in shown.values()), f"a page with python examples and (almost) no checked value: {shown}"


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


def marked_table(marker: str) -> list[list[str]]:
    """The cells of the table right after ``<!-- marker -->`` in the one page that has it (header and separator rows left out)."""
    tag = f"<!-- {marker} -->"
    holders = [document for document in DOCUMENTS if tag in document.read_text(encoding="utf-8")]
    assert len(holders) == 1 and holders[0].read_text(encoding="utf-8").count(tag) == 1, f"exactly one page needs one {tag}: {holders}"
    rows = []
    for line in holders[0].read_text(encoding="utf-8").split(tag, 1)[1].lstrip("\n").splitlines():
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


def model_defaults(model: type[BaseModel], leave_out: tuple[str, ...] = ()) -> dict[str, str]:
    return {name: default_text(info) for name, info in model.model_fields.items() if name not in leave_out}


FIELD_TABLES = {"common", *planner.FAMILIES, "min_time", "dh_joint", "task_plan"}
"""Every ``<!-- fields: NAME -->`` table a page may have; each is compared to its model below."""


def test_every_field_table_is_one_the_tests_compare_to_its_model():
    for document in DOCUMENTS:
        for name in re.findall(r"<!-- fields: (\w+) -->", document.read_text(encoding="utf-8")):
            assert name in FIELD_TABLES, f"{where(document)}: no test compares the table 'fields: {name}' to the code"


def test_every_family_table_lists_exactly_the_model_fields_with_their_defaults():
    common = names_and_defaults(marked_table("fields: common"))
    assert common == model_defaults(Problem)
    for name, family in planner.FAMILIES.items():
        own = names_and_defaults(marked_table(f"fields: {name}"))
        assert not set(own) & set(common), f"{name}: the common fields belong in the common table only"
        assert {**own, **common} == model_defaults(family.request_model, ("method",)), (
            f"the {name} table does not match {family.request_model.__name__}"
        )
    assert re.findall(r"<!-- fields: (\w+) -->", page("families.md")) == ["common", *planner.FAMILIES], (
        "one table per family, in the registry's order"
    )


def test_the_min_time_table_lists_every_field_and_method_option():
    table = names_and_defaults(marked_table("fields: min_time"))
    expected = {}
    model = next(iter(MIN_TIME_MODELS.values()))  # every family's min-time model adds the same fields
    for name in MIN_TIME_FIELDS:
        method = METHODS.get(name)
        if method is not None and method.Options is not None:
            expected.update({f"{name}.{option}": default_text(info) for option, info in method.Options.model_fields.items()})
        else:
            expected[name] = default_text(model.model_fields[name])
    assert table == expected


def test_the_robot_and_task_plan_tables_list_the_model_fields():
    assert names_and_defaults(marked_table("fields: dh_joint")) == model_defaults(DHJoint)
    assert names_and_defaults(marked_table("fields: task_plan")) == model_defaults(TaskPlanRequest, ("method",))


def test_the_caps_table_is_settings_limits():
    rows = marked_table("caps")
    limits = Settings().limits()
    assert [row[0].strip("`") for row in rows] == [entry["env"] for entry in limits]
    fields = {**Settings.model_fields, **Caps.model_fields}
    assert {row[0].strip("`"): row[1].strip("`") for row in rows} == {e["env"]: default_text(fields[e["name"]]) for e in limits}


def test_the_settings_table_lists_every_other_variable():
    rows = marked_table("settings")
    fields = {**ServeOptions.model_fields, **{n: info for n, info in Settings.model_fields.items() if n not in SERVICE_LIMITS}}
    expected = {env_name(name): default_text(info) for name, info in fields.items()}
    assert {row[0].strip("`"): row[1].strip("`") for row in rows} == expected


def test_the_endpoints_table_lists_every_route():
    from api.app import app

    routes = {f"{method.upper()} {path}" for path, operations in app.openapi()["paths"].items() for method in operations}
    start = page("serving.md").split("| endpoint | answers |", 1)[1]
    cells = [line.split("|")[1] for line in start.split("\n\n", 1)[0].splitlines()[2:]]
    shown = {name for cell in cells for name in re.findall(r"`((?:GET|POST) /[^`]*)`", cell)}
    assert shown - {"GET /docs", "GET /"} == routes


def test_the_min_time_methods_are_the_registry():
    assert re.findall(r"^- `(\w+)`:", page("min-time.md"), re.M) == list(METHODS)


def test_the_plan_attributes_table_names_attributes_of_plan():
    start = page("families.md").split("| attribute | what it is |", 1)[1]
    names = [line.split("|")[1].strip().strip("`").removesuffix("()") for line in start.split("\n\n", 1)[0].splitlines()[2:]]
    plan = planner.cubic_spline([0, 1], [0, 1], limits={"velocity": 10})
    assert len(names) >= 8 and [name for name in names if not hasattr(plan, name)] == []


def test_the_named_constructors_take_the_shown_positional_arguments():
    shown = dict(re.findall(r"`planner\.(\w+)\(([\w, ]+), \.\.\.\)`", page("families.md")))
    assert set(shown) == set(planner.FAMILIES)
    for name, family in planner.FAMILIES.items():
        assert tuple(shown[name].split(", ")) == family.positional, name


# ---------- commands ----------


def commands(source: str) -> list[str]:
    """Every command of the page's sh blocks: continuation lines joined, comments left out."""
    found = []
    for _, body in blocks(source, "sh"):
        for line in body.replace("\\\n", " ").splitlines():
            line = line.split(" #", 1)[0].strip()
            if line and not line.startswith("#"):
                found.append(line)
    return found


def curl_commands(source: str) -> list[list[str]]:
    return [shlex.split(command) for command in commands(source) if command.startswith("curl ")]


ERROR_EXAMPLE = "<!-- error example -->"
"""Marks a page's failing request (the next sh block) and the 422 it gets (the json block after it)."""

SETUP_COMMANDS = (
    "python3 -m venv .venv && .venv/bin/pip install -e . -c constraints.txt && .venv/bin/planner serve",
    "python3 -m venv .venv && .venv/bin/pip install -e '.[test]' -c constraints.txt && .venv/bin/pytest -q",
)
"""The README's two commands: set up and start the service, set up and run the tests (CI runs them as written)."""
NOT_RUN_HERE = {
    ".venv/bin/planner serve --host 127.0.0.1 --port 8000 --workers 1": "the live server below runs it on a free port",
    ".venv/bin/planner batch in.jsonl out.jsonl --fields duration,time_scaling,limits_check,peaks": "tests/planner/test_batch_cli.py",
    ".venv/bin/planner batch in.jsonl out.jsonl --scheduler tcp://HOST:8786 --kind min-time --resume": "needs a Dask scheduler at HOST",
    "docker build -t trajectory-planner .": "needs Docker; tests/test_dockerfile.py checks the Dockerfile",
    "docker run --rm -p 8000:8000 trajectory-planner": "needs Docker",
}
"""The commands shown that these tests do not run, and where they are covered instead."""


def shown_commands() -> list[tuple[Path, str]]:
    return [(document, command) for document in RUN for command in commands(document.read_text(encoding="utf-8"))]


def test_every_command_shown_is_run_or_accounted_for():
    for document, command in shown_commands():
        runs = command.startswith(("curl ", ".venv/bin/planner "))
        assert runs or command in SETUP_COMMANDS or command in NOT_RUN_HERE, f"{where(document)} shows `{command}`, which no test runs"
    readme = commands(text())
    assert [command for command in readme if command.startswith("python3 -m venv")] == list(SETUP_COMMANDS)
    assert "pip install -q -e '.[test]' -c constraints.txt" in (ROOT / ".ci" / "run").read_text() and (ROOT / "constraints.txt").exists()
    assert all(command in {c for _, c in shown_commands()} for command in NOT_RUN_HERE), "an entry of NOT_RUN_HERE no page shows"


def test_every_curl_body_is_valid_for_its_endpoint():
    posted = 0
    for document in RUN:
        source = document.read_text(encoding="utf-8")
        if ERROR_EXAMPLE in source:  # the failing request is the 422 example's
            before, after = source.split(ERROR_EXAMPLE, 1)
            source = before + after[BLOCK.search(after).end() :]
        for words in curl_commands(source):
            if "-d" not in words:
                continue
            url = next(w for w in words if w.startswith("http"))
            data = words[words.index("-d") + 1]
            body = json.loads(page_files(document.read_text(encoding="utf-8"))[data[1:]] if data.startswith("@") else data)
            if "/v1/min-time" in url or "kind=min-time" in url:
                parse_min_time(body)
            elif "/v1/task-plan" in url:
                TaskPlanRequest.model_validate(body)
            else:
                planner.parse_problem(body)
            posted += 1
    assert posted >= 5


def shown_error() -> tuple[str, dict]:
    """The failing curl command of the pages and the JSON they show for it."""
    holders = [document for document in RUN if ERROR_EXAMPLE in document.read_text(encoding="utf-8")]
    assert len(holders) == 1, f"exactly one page needs {ERROR_EXAMPLE}"
    after = holders[0].read_text(encoding="utf-8").split(ERROR_EXAMPLE, 1)[1]
    (command, *_) = commands(after)
    return command, json.loads(blocks(after, "json")[0][1])


def test_the_shown_422_is_what_the_app_answers():
    from fastapi.testclient import TestClient

    from api.app import app

    command, shown = shown_error()
    words = shlex.split(command)
    client = TestClient(app)  # validation only: no lifespan, no solver workers
    response = client.post("/v1/plan", content=words[words.index("-d") + 1], headers={"content-type": "application/json"})
    assert response.status_code == 422
    assert response.json() == shown


def run_curl(words: list[str], base_url: str, directory: Path) -> bytes:
    """A page's curl command against ``base_url``: the real curl when there is one, else the same request by httpx."""
    words = [next((word.replace(host, base_url) for host in SHOWN_HOSTS if host in word), word) for word in words]
    if shutil.which("curl"):
        finished = subprocess.run(words, cwd=directory, capture_output=True, timeout=120)
        assert finished.returncode == 0, (words, finished.stderr)
        return finished.stdout
    options = dict(zip(words[1::1], words[2::1]))
    data = options.get("-d")
    if data is not None and data.startswith("@"):
        data = (directory / data[1:]).read_text(encoding="utf-8")
    headers = dict(h.split(": ", 1) for w, h in zip(words, words[1:]) if w == "-H")
    url = next(w for w in words if w.startswith("http"))
    response = httpx.request(options.get("-X", "POST" if data else "GET"), url, content=data, headers=headers, timeout=120)
    assert "-f" not in words and "-fsS" not in words or response.status_code < 400, response.text
    if "-o" in options:
        (directory / options["-o"]).write_bytes(response.content)
        return b""
    return response.content


@pytest.fixture(scope="module")
def live_server():
    """``planner serve`` with the README's serve options (its port a free one), for the pages' curl commands."""
    from tests.live_server import running_server

    (serve,) = [command for command in NOT_RUN_HERE if " serve " in command]
    words = shlex.split(serve)[2:]
    at = words.index("--port")
    with running_server(*words[:at], *words[at + 2 :]) as server:
        yield server


def test_every_curl_command_runs_against_the_live_server(live_server, tmp_path):
    error_command, error_shown = shown_error()
    ran = 0
    for document in RUN:
        directory = tmp_path / document.stem
        directory.mkdir()
        write_page_files(document, directory)
        for command in commands(document.read_text(encoding="utf-8")):
            if not command.startswith("curl "):
                continue
            words = shlex.split(command)
            output = run_curl(words, live_server.base_url, directory)
            ran += 1
            if "-o" in words:
                written = (directory / words[words.index("-o") + 1]).read_bytes()
                assert b"<svg" in written[:2000] or written.startswith(b"\x89PNG"), (command, written[:200])
                continue
            answer = json.loads(output)
            if command == error_command:
                assert answer == error_shown, answer
            else:
                assert "detail" not in answer, (where(document), command, answer)
    assert ran >= 7


def test_every_planner_command_runs_as_written(tmp_path):
    """The pages' ``.venv/bin/planner ...`` lines, in a directory laid out as the repository (``.venv/bin``: this
    environment's, ``problems/``: the repository's), each exiting 0 with its answer on standard output."""
    program = Path(sys.executable).parent / "planner"
    if not program.exists():
        pytest.skip(f"no planner console script beside {sys.executable}")
    (tmp_path / ".venv").mkdir()
    (tmp_path / ".venv" / "bin").symlink_to(program.parent)
    (tmp_path / "problems").symlink_to(ROOT / "problems")
    ran = 0
    for document, command in shown_commands():
        if not command.startswith(".venv/bin/planner ") or command in NOT_RUN_HERE:
            continue
        finished = subprocess.run(shlex.split(command), cwd=tmp_path, capture_output=True, text=True, timeout=300)
        assert finished.returncode == 0, (where(document), command, finished.stderr[-3000:])
        assert finished.stdout.strip() or "--plot" in command, (command, finished.stdout)
        ran += 1
    assert ran >= 6
    assert (tmp_path / "out.png").read_bytes().startswith(b"\x89PNG")


# ---------- names, links, wording ----------


def test_named_problems_links_paths_and_names_exist():
    known = set(problems.all_problems())
    missing = []
    for document in DOCUMENTS:
        source = document.read_text(encoding="utf-8")
        label = where(document)
        for name in sorted(set(re.findall(r"\b((?:min-time-)?seed-\d{3}[a-z0-9-]*\*?|panda-[a-z-]*\*?)", source))):
            if name.endswith("*"):  # a pattern of file names
                if not list((ROOT / "problems").glob(f"{name}.json")):
                    missing.append(f"{label} names {name}.json, which no worked problem matches")
            elif not name.endswith("-") and name != "panda" and name not in known and not (ROOT / "problems" / f"{name}.json").exists():
                missing.append(f"{label} names {name}, which is not a worked problem")
        for target, anchor in re.findall(r"\]\(([^)#:]*)(?:#([^)]*))?\)", source):
            linked = (document.parent / target) if target else document
            if not linked.exists():
                missing.append(f"{label} links to {target}, which does not exist")
            elif anchor and linked.suffix == ".md" and anchor not in anchors(linked):
                missing.append(f"{label} links to {target}#{anchor}: no such heading")
        for path in re.findall(r"`((?:planner|api|tests|bench|problems|docs)/[\w/.*-]*)`", source):
            if not list(ROOT.glob(path.rstrip("/"))):
                missing.append(f"{label} names {path}, which is not in the repository")
        for dotted in sorted(set(re.findall(r"`((?:planner|api)(?:\.\w+)+)", source))):
            if not resolves(dotted):
                missing.append(f"{label} names {dotted}, which is not importable")
    assert not missing, "\n".join(missing)


def anchors(document: Path) -> set[str]:
    """The anchors of a page's headings, as GitHub makes them: lower case, punctuation dropped, spaces as hyphens."""
    headings = re.findall(r"^#+ (.+)$", BLOCK.sub("", document.read_text(encoding="utf-8")), re.M)
    return {re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-") for heading in headings}


def resolves(dotted: str) -> bool:
    """``planner.a.b.c``: the longest importable module prefix, then attributes."""
    parts = dotted.split(".")
    for split in range(len(parts), 0, -1):
        try:
            value = importlib.import_module(".".join(parts[:split]))
        except ImportError:
            continue
        for attribute in parts[split:]:
            if not hasattr(value, attribute):
                return False
            value = getattr(value, attribute)
        return True
    return False


@pytest.mark.parametrize("document", DOCUMENTS, ids=where)
def test_no_issue_numbers_or_outside_paths(document):
    words = document.read_text(encoding="utf-8")
    assert "../shared" not in words
    assert not re.search(r"[Ii]ssue \d+", words)
    assert document != README or not re.search(r"#\d", words), "the README names no issue numbers"
    assert "contract v1" not in words.lower()


def test_the_readme_is_a_front_door():
    """At most 15 KB, and the first screen (before the docs list) has the two commands, a Python and a curl example."""
    source = text()
    assert len(source.encode()) <= 15_000, len(source.encode())
    first = source.split("## Documentation", 1)[0]
    assert all(command in first for command in SETUP_COMMANDS) and "```python" in first and "curl " in first
