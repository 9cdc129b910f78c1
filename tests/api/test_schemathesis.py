"""schemathesis against the app's own OpenAPI schema: no server errors, every response conforms to the
declared schema, schema-invalid bodies are rejected. Bounded: fixed seed, no example database.

Schema-valid bodies may still be rejected (422) by the cross-field rules a JSON schema cannot state, so the
"positive data acceptance" check is off. Those rules are few and listed in docs/serving.md ("Validation"):
list lengths that must agree (positions vs times, joint counts, joint_names), strictly increasing and
not-too-close times, periodic ends equal, boundary fields that depend on `boundary`/`degree`,
over-determined via_points, limits required by `time_scaling`/`enforce_limits`, samples x joints caps.
"""

import pytest
import schemathesis
from hypothesis import HealthCheck, settings
from schemathesis.generation.hypothesis import builder
from schemathesis.specs.openapi.checks import positive_data_acceptance

from api.app import create_app
from api.settings import Settings

LAZY_COVERAGE = "_coverage_examples_to_add"
"""Attribute of an operation's test: schemathesis's own ``add_coverage`` call, deferred to the test's set-up."""
_add_coverage = builder.add_coverage


def _add_coverage_at_setup(test, *args, **kwargs):
    """schemathesis builds every operation's coverage examples (hypothesis explicit examples) while it collects, ~10 CPU-s
    that every pytest-xdist worker would pay, since each collects every test: here the same call, with the same arguments,
    runs in the set-up of the operation's test (add_coverage_examples), on the worker that runs it. The examples and
    their order are schemathesis's own (appended after the operation's schema examples, as at collection)."""
    setattr(test, LAZY_COVERAGE, lambda: _add_coverage(test, *args, **kwargs))
    return test


builder.add_coverage = _add_coverage_at_setup

# no start-up warm-up: /healthz answers 200 from the first request (during a warm-up it is 503 starting, by design)
schema = schemathesis.openapi.from_asgi("/openapi.json", create_app(Settings(warm_up=False)))


@pytest.fixture(autouse=True)
def add_coverage_examples(request):
    """The deferred coverage examples of this operation's test (_add_coverage_at_setup), added before it runs; the
    schemathesis plugin reads its marks and hypothesis its explicit examples only then."""
    add = request.node.obj.__dict__.pop(LAZY_COVERAGE, None)
    if add is not None:
        assert add() is request.node.obj  # add_coverage decorates in place: the examples are on the test that runs


@pytest.mark.slow
@schema.parametrize()
@settings(max_examples=100, derandomize=True, database=None, deadline=None, suppress_health_check=list(HealthCheck))
def test_schema_conformance_and_no_server_errors(case):
    case.call_and_validate(excluded_checks=[positive_data_acceptance])
