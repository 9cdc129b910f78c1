"""The routers of the service; a new resource is one module here and one entry in ``ROUTERS``."""
from __future__ import annotations

from fastapi import APIRouter

from api.routes import health, plan

ROUTERS: list[APIRouter] = [
    health.router,
    plan.router,
]
