"""The seed problems as request bodies, read from their worked-problem files (``problems/*.json``, the one
source of the bodies), without the fields that shape only the response (basis, samples, joint names)."""

import problems

RESPONSE_ONLY = ("basis", "samples", "joint_names")

SEED_000 = problems.body("seed-000-four-three-four", drop=RESPONSE_ONLY)
SEED_001 = problems.body("min-time-seed-001")
SEED_002 = problems.body("seed-002-timing-law", drop=RESPONSE_ONLY)
SEED_003 = problems.body("min-time-seed-003")
SEED_004 = problems.body("seed-004-pr-via-point", drop=RESPONSE_ONLY)

# min-time bodies
SEED_000_LIMITED = problems.body("min-time-seed-000")
SEED_004_LIMITED = problems.body("min-time-seed-004")
HEAVY_MIN_TIME = {
    "method": "cubic_spline",
    "times": list(range(300)),
    "positions": [(-1) ** k * 10.0 for k in range(300)],
    "limits": {"velocity": 5, "acceleration": 20},
    "methods": ["toppra", "optimized_durations"],
    "toppra": {"gridpoints": 20_000},
    "optimized_durations": {"max_wall_time_s": 15, "max_iterations": 2000},
}
"""TOPP-RA at 20,000 gridpoints (about 1 s on a quiet machine), then duration optimization, which answers by the request's
budget: a heavy body, but not one that outlasts a deadline (tests that need that use tests.slow_app or tests.held_batch)."""
