"""Property tests of the API against its own OpenAPI schema (schemathesis + Hypothesis).

For every operation of ``/openapi.json``, generated requests (valid ones and, for the POST
bodies, ones that break the schema) must get an answer the schema documents: no 5xx, a
documented status code, a body and content type that match the declared response schema.
Schemathesis's ``positive_data_acceptance`` check is left out on purpose: a body can fit the
schema and still be refused with a 422 (a negative gain, a ``J`` that is not positive definite);
that is by design, and the 422 body is itself checked against the schema.

The app runs with small limits so that a generated ``t_final = 1e300`` or twelve runs stay
cheap (steps, points and wall time are capped: 413), and with a short certificate wall time so
that generated parameters do not make every example wait for SymPy (the 413 and 429 answers
are part of the schema too).
"""

from __future__ import annotations

import warnings

import schemathesis
from hypothesis import HealthCheck, settings
from schemathesis.checks import not_a_server_error
from schemathesis.specs.openapi.checks import (
    content_type_conformance,
    response_schema_conformance,
    status_code_conformance,
)

from lasalle.web import Limits, create_app

with warnings.catch_warnings():  # Starlette >= 1.10 asks for httpx2, which is not a dependency
    warnings.simplefilter("ignore")
    import starlette.testclient  # noqa: F401  (schemathesis calls ASGI apps through it)

LIMITS = Limits(max_runs=4, max_points=4000, max_steps=5000, max_sweep_cells=9, max_sweep_points=8000,
                wall_time_s=2.0, verify_wall_time_s=0.5)

app = create_app(LIMITS, warm=False)
schema = schemathesis.openapi.from_asgi("/openapi.json", app)

CHECKS = [not_a_server_error, status_code_conformance, content_type_conformance, response_schema_conformance]


@schema.include(method="POST", path_regex="^/api/(simulate|sweep)$").parametrize()
@settings(max_examples=30, deadline=None, suppress_health_check=list(HealthCheck))
def test_simulate_and_sweep_conform(case):
    case.call_and_validate(checks=CHECKS)


@schema.include(method="POST", path="/api/verify").parametrize()
@settings(max_examples=12, deadline=None, suppress_health_check=list(HealthCheck))
def test_verify_conforms(case):
    case.call_and_validate(checks=CHECKS)


@schema.include(method="GET").parametrize()
@settings(max_examples=5, deadline=None, suppress_health_check=list(HealthCheck))
def test_get_endpoints_conform(case):
    case.call_and_validate(checks=CHECKS)
