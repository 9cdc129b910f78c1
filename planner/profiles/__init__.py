"""One-joint motion profiles in closed form: trapezoidal (LSPB) and double-S (jerk-limited), and their synchronization."""
