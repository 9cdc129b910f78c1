"""schemathesis against the app's own OpenAPI schema: no server errors, every response conforms to the
declared schema, schema-invalid bodies are rejected. Bounded: fixed seed, no example database.

Schema-valid bodies may still be rejected (422) by the cross-field rules a JSON schema cannot state, so the
"positive data acceptance" check is off. Those rules are few and listed in README ("Validation"):
list lengths that must agree (positions vs times, joint counts, joint_names), strictly increasing and
not-too-close times, periodic ends equal, boundary fields that depend on `boundary`/`degree`,
over-determined via_points, limits required by `time_scaling`/`enforce_limits`, samples x joints caps.
"""

import schemathesis
from hypothesis import HealthCheck, settings
from schemathesis.specs.openapi.checks import positive_data_acceptance

from api.app import create_app
from api.settings import Settings

# no start-up warm-up: /healthz answers 200 from the first request (during a warm-up it is 503 starting, by design)
schema = schemathesis.openapi.from_asgi("/openapi.json", create_app(Settings(warm_up=False)))


@schema.parametrize()
@settings(max_examples=100, derandomize=True, database=None, deadline=None, suppress_health_check=list(HealthCheck))
def test_schema_conformance_and_no_server_errors(case):
    case.call_and_validate(excluded_checks=[positive_data_acceptance])
