"""The ``planner`` command line: solve a problem file, or serve the HTTP API.

Exit codes: 0 success, 1 expected values not reproduced, 2 bad input (message on stderr).
"""
from __future__ import annotations

import argparse
import json
import sys

from .errors import PlannerError


def _load(path: str) -> dict:
    with open(path, encoding="utf-8") as handle:
        data = json.load(handle)
    return data.get("body", data) if isinstance(data, dict) else data


def _solve(args) -> int:
    from .plan import plan

    try:
        body = _load(args.file)
        result = plan(body)
    except (OSError, json.JSONDecodeError) as error:
        print(f"planner: cannot read {args.file}: {error}", file=sys.stderr)
        return 2
    except PlannerError as error:
        print(f"planner: {error.message}", file=sys.stderr)
        return 2
    print(json.dumps(result, indent=None if args.json else 2))
    return 0


def _serve(args) -> int:
    """uvicorn on api.app:app; options left out default to PLANNER_HOST/PORT/WORKERS/LOG_LEVEL, then 127.0.0.1:8000, 1, info."""
    import os

    import uvicorn

    host = args.host or os.environ.get("PLANNER_HOST", "127.0.0.1")
    port = args.port if args.port is not None else int(os.environ.get("PLANNER_PORT", "8000"))
    workers = args.workers if args.workers is not None else int(os.environ.get("PLANNER_WORKERS", "1"))
    log_level = args.log_level or os.environ.get("PLANNER_LOG_LEVEL", "info")
    uvicorn.run("api.app:app", host=host, port=port, workers=workers, log_level=log_level)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="planner", description="Joint-space trajectory planner.")
    sub = parser.add_subparsers(dest="command", required=True)
    solve = sub.add_parser("solve", help="solve a problem file (a plan body, or a problem file with a 'body')")
    solve.add_argument("file")
    solve.add_argument("--json", action="store_true", help="print the exact API response on one line")
    solve.set_defaults(run=_solve)
    serve = sub.add_parser("serve", help="start the HTTP service (uvicorn)")
    serve.add_argument("--host", help="bind address (env PLANNER_HOST, default 127.0.0.1)")
    serve.add_argument("--port", type=int, help="port (env PLANNER_PORT, default 8000)")
    serve.add_argument("--workers", type=int, help="worker processes (env PLANNER_WORKERS, default 1)")
    serve.add_argument("--log-level", help="uvicorn log level (env PLANNER_LOG_LEVEL, default info)")
    serve.set_defaults(run=_serve)
    args = parser.parse_args(argv)
    return args.run(args)


if __name__ == "__main__":
    sys.exit(main())
