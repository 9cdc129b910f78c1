"""Task-space planning: a Cartesian path for a robot's tip, a timing law s(t), and its mapping to the joints.

    >>> from planner.task import task_plan, forward_report
    >>> plan = task_plan(body)          # a TaskPlan: plan.joints, plan.target, plan.achieved, plan.singularity, ...
    >>> plan.response()                 # the JSON of POST /v1/task-plan
    >>> forward_report(joint_plan.trajectory, robot, times)   # the task view of any joint motion

Modules: ``schema`` (the request), ``paths`` (line, waypoints), ``orientation`` (rotations, the geodesic),
``timing`` (s(t) from the families), ``kinematics`` (q' = J^+ r', q'' = J^+ (r'' - J' q')), ``plan`` (the planner),
``forward`` (task samples and singularities of a joint motion), ``min_time`` (along the task path), ``plot``.
"""

from .forward import forward_report, singularity_report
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
    "singularity_report",
]
