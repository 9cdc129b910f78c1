"""The segment-duration NLP of ``optimized_durations``: the family's recorded conditions (record), the cached CasADi
NLP over the durations and coefficients (model), and the exchange method that solves and verifies it (exchange)."""

from .exchange import Outcome, applicable, hermite_motion, optimize, position_bounds, start_reason
from .model import BUILDS, clear_nlp_cache
from .record import FamilyConditions, RecordingSpace, continuity_order, hermite_order, hermite_start_applies, record_conditions

__all__ = [
    "BUILDS",
    "FamilyConditions",
    "Outcome",
    "RecordingSpace",
    "applicable",
    "clear_nlp_cache",
    "continuity_order",
    "hermite_motion",
    "hermite_order",
    "hermite_start_applies",
    "optimize",
    "position_bounds",
    "record_conditions",
    "start_reason",
]
