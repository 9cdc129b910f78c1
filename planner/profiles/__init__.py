"""One-joint motion profiles in closed form: trapezoidal (LSPB) and double-S (jerk-limited), and their synchronization."""

MERGE = 1e-12
"""Phase boundaries closer than this share of the duration are one break (the assembly of the joints' phases)."""
MAX_BINDING_PHASES = 64
"""Binding phases reported at most."""
