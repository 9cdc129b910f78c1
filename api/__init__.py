"""HTTP service of the trajectory planner (contract v1): routes, schemas, settings and error mapping only.

The planning itself lives in the ``planner`` library; ``api.app:app`` is the ASGI application.
"""
