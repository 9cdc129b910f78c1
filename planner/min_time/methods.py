"""The registry of minimum-time methods, in their default order of answer.

To add a method (one file and one line here):

1. write ``planner/min_time/<name>.py`` with ``run(context: MethodContext) -> MethodResult`` and
   ``METHOD = MinTimeMethod(name, run, summary=..., Options=..., ...)`` (``planner.min_time.method``), setting
   its capability flags: ``same_path`` (it keeps the planned geometric path), ``anytime`` (it uses what is left
   of the budget, so it runs last), ``through_knots``, ``colour``/``line_style`` (its curve in the plots) and
   ``along_path`` (it can time a path given as geometry alone, so a task-space minimum time runs it);
2. add its module's name to ``MODULES``.

What follows from here: the request's ``methods`` list and the method's options field (planner.min_time.schema),
the task-space min-time's list and which methods keep the task path (planner.task.min_time), the figure's
colours (planner.plot), the OpenAPI docs and the CLI table.
"""

from __future__ import annotations

from importlib import import_module

from .method import MinTimeMethod

MODULES = ("uniform", "toppra_method", "ruckig_method", "optimized_durations")
METHODS: dict[str, MinTimeMethod] = {m.name: m for m in (import_module(f"{__package__}.{module}").METHOD for module in MODULES)}
BASELINE = "uniform_scaling"
"""The method every comparison computes first: its scaled plan is the others' starting point."""
