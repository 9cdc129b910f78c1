"""The plan kind's answer (``planner.kinds.KINDS["plan"].answer``): a body's plan response, built only for the
requested ``fields``."""

from __future__ import annotations

import numpy as np

from ..contract import response
from ..plan import overflow_is_typed, parse_problem, solve


def plan_response(body: dict, fields: tuple[str, ...] | None = None) -> dict:
    """``planner.plan(body)`` with numpy arrays for the large fields (the same numbers, bit for bit; orjson writes
    them without building Python lists), or with ``fields`` only those top-level keys.

    The one serializer builds it (``planner.contract.response(plan, fields=fields, lists=False)``; for a problem with
    a robot ``planner.task.forward.plan_response``, which adds ``task_space``). Fields without ``samples`` never
    sample the trajectory, and the same checks as the full response run first, so an item fails exactly when
    ``planner.plan`` does."""
    plan = solve(parse_problem(body))
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"), overflow_is_typed():
        if plan.robot is None:
            return response(plan, fields=fields, lists=False, release=True)
        from ..task.forward import plan_response as with_task_space  # loads Pinocchio

        return with_task_space(plan, fields=fields, lists=False, release=True)
