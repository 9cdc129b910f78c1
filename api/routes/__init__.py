"""The routers of the service; a new resource is one module here and one entry in ``ROUTERS``."""

from __future__ import annotations

from fastapi import APIRouter

from api.routes import batch, health, limits, min_time, page, plan, plot, problems, robots, task_plan

ROUTERS: list[APIRouter] = [
    health.router,
    limits.router,
    plan.router,
    min_time.router,
    plot.router,
    problems.router,
    robots.router,
    task_plan.router,
    batch.router,
    page.router,
]
