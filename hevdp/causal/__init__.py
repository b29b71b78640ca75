"""Causal operating strategies (thesis ch. 3) simulated forward on the DP's own problem arrays,
so that they can be benchmarked against the DP optimum (docs/causal.md)."""
