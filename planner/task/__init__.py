"""Task-space planning: a Cartesian path for a robot's tip, a timing law s(t), and its mapping to the joints.

    >>> from planner.task import task_plan, forward_report
    >>> plan = task_plan(body)          # a TaskPlan: plan.joints, plan.target, plan.achieved, plan.singularity, ...
    >>> plan.response()                 # the JSON of POST /v1/task-plan
    >>> forward_report(joint_plan.trajectory, robot, times)   # the task view of any joint motion
    >>> plan_response(joint_plan)       # planner.contract.response + task_space (forward.plan_response)

Modules, bottom up: ``orientation`` (rotations, the geodesic), ``paths`` (line, waypoints), ``schema`` (the request),
``timing`` (s(t) from the families, TimedPath), ``kinematics`` (q' = J^+ r', q'' = J^+ (r'' - J' q')), ``forward``
(task samples and singularities of a joint motion, ``plan_response``), ``mapping`` (pointwise and joint_spline:
IK to joint motion, immutable results), ``report`` (task error, peaks, limit check, time scaling), ``response``
(the JSON), ``plan`` (TaskPlan: setup + mapped + report), ``min_time`` (along the task path), ``plot``.

To add a robot to the catalogue (it is then a ``robot`` name of every body, POST /v1/task-plan included):

1. write ``planner/robots/catalogue/<name>.json``: ``{"name", "title", "source", "robot": {"dh": ...}, "sources":
   {field: where the number comes from}}`` (the DH spec of ``planner.robots.schema``, with joint limits);
2. for a closed-form inverse kinematics (optional): a function ``(robot, target, task) -> [q, ...] | None`` in
   ``planner/robots/closed_form.py``, entered in its ``CLOSED_FORMS`` and ``TASK_OF``, and ``"closed_form": "<name>"``
   in the file (checked against Pinocchio's forward kinematics when the robot is first built);
3. list it in ``tests/planner/robots/test_catalogue.py`` (names and joint counts) and in the robot list of
   ``docs/task-space.md``. Nothing in ``planner/task`` changes: the task planner reads the Robot only.
"""

from .forward import forward_report, plan_response, singularity_report
from .plan import TaskPlan, parse_task_plan, solve_task_plan, task_plan, task_plan_response
from .schema import TaskPlanRequest

__all__ = [
    "TaskPlan",
    "TaskPlanRequest",
    "task_plan",
    "task_plan_response",
    "parse_task_plan",
    "solve_task_plan",
    "forward_report",
    "plan_response",
    "singularity_report",
]
