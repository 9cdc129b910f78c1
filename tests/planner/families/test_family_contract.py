"""The family contract (planner.families.family): conditions on a given space, or a closed form; Solution.

References: the family solved on a plain CoefficientSpace against the same conditions recorded by the duration NLP's
RecordingSpace, and a closed-form family's known peaks and knot states against the generic root finding and the
evaluation of its own trajectory."""

import numpy as np
import pytest

import planner
from planner import analysis
from planner.families.family import Family, QPRequest, Solution
from planner.min_time import nlp
from tests.seeds import SEED_000, SEED_001, SEED_002, SEED_004, SEED_004_LIMITED

CONDITION_BODIES = {
    "four_three_four": SEED_000,
    "cubic_spline": SEED_001,
    "quintic": SEED_002,
    "via_points": SEED_004,
}
ORDERS = {"velocity": 1, "acceleration": 2, "jerk": 3}


def problem_of(body):
    return planner.FAMILIES[body["method"]].request_model.model_validate(body)


def test_a_family_gives_conditions_with_degrees_or_its_own_solve():
    model = planner.FAMILIES["quintic"].request_model
    conditions = planner.FAMILIES["quintic"].conditions
    with pytest.raises(ValueError, match="either conditions and degrees, or its own_solve"):
        Family("neither", model, summary="no way to solve")
    with pytest.raises(ValueError):
        Family("both", model, summary="two ways", conditions=conditions, degrees=lambda problem: 5, own_solve=lambda problem: None)
    with pytest.raises(ValueError):
        Family("no degrees", model, summary="no space", conditions=conditions)
    assert set(CONDITION_BODIES) == {name for name, family in planner.FAMILIES.items() if family.conditions is not None}


@pytest.mark.parametrize("name", list(CONDITION_BODIES))
def test_the_recorded_conditions_are_the_ones_the_family_solves(name):
    """The NLP's recording of a family's conditions, solved as the family asks, is the family's own solution exactly,
    and its public values are the space's own (the values every VALUE block is written from)."""
    problem = problem_of(CONDITION_BODIES[name])
    family = planner.FAMILIES[name]
    solution = family.solve(problem)
    assert isinstance(solution, Solution) and solution.peaks is None and solution.knot_states is None and solution.bound is None
    recorded = nlp.record_conditions(problem)
    again, _ = recorded.qp.solve(recorded.space)
    np.testing.assert_array_equal(again.coefficients, solution.trajectory.coefficients)
    np.testing.assert_array_equal(again.breaks, problem.knot_times)
    plain = family.space(problem)
    family.conditions(problem, plain)
    structure = plain.structure()
    rows = structure.value_rows.size
    written = structure.write_values(recorded.space.values, np.empty((rows, problem.dof)))
    np.testing.assert_array_equal(written, structure.write_values(plain._values, np.empty((rows, problem.dof))))


def test_the_limit_qp_is_asked_for_by_enforce_limits_and_is_not_the_nlps():
    limited = nlp.record_conditions(problem_of({**SEED_004_LIMITED, "enforce_limits": True}))
    assert limited.limited and limited.qp.limits and limited.qp.backend == "qpoases"
    assert "enforce_limits" in nlp.applicable(limited, limited.qp.limits)
    free = nlp.record_conditions(problem_of(SEED_004_LIMITED))
    assert not free.limited and free.qp == QPRequest(2)  # degree 3: the acceleration cost
    assert nlp.record_conditions(problem_of({**SEED_004, "degree": 5})).cost_order == 3  # degree 5: the jerk cost


@pytest.mark.parametrize("method", ["trapezoidal", "double_s"])
def test_a_closed_form_familys_known_values_are_its_trajectorys(method):
    """The compiled rest-to-rest path knows its peaks, knot states and a derivative bound: the peaks are the generic
    root finding's (up to the side of a tie) and the trajectory's own values at their instants, the knot states its
    evaluation at the breaks, the bound above every derivative coefficient; none of them is in the solver record."""
    limits = {"velocity": [1.0, 2.0], "acceleration": [3.0, 4.0], "jerk": [20.0, 30.0]}
    if method == "trapezoidal":
        del limits["jerk"]
    problem = problem_of({"method": method, "positions": [[0.0, 1.0], [1.0, -2.0]], "limits": limits, "start_time": 0.5})
    solution = planner.FAMILIES[method].solve(problem)
    trajectory = solution.trajectory
    assert solution.peaks is not None and "known" not in solution.solver
    generic = analysis.peaks(trajectory)
    for quantity, (values, instants) in solution.peaks.items():
        np.testing.assert_allclose(np.abs(values), np.abs(generic[quantity][0]), rtol=1e-12)
        if ORDERS[quantity] < trajectory.coefficients.shape[2] - 1:  # continuous (velocity; double-S: acceleration too)
            at = np.array([trajectory(np.array([t]), ORDERS[quantity])[0, j] for j, t in enumerate(instants)])
            np.testing.assert_allclose(at, values, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(solution.knot_states, trajectory.knot_states(3), rtol=1e-12, atol=1e-12)
    assert solution.bound >= np.abs(trajectory.derivative_stack()).max()
    # the plan takes them: its peaks and knot states are the known ones
    plan = planner.solve(problem, time_scaling="none")
    np.testing.assert_array_equal(plan.peak_lists["velocity"][0], solution.peaks["velocity"][0])
