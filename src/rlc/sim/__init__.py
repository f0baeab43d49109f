"""Sampled-data simulation: compiled loop, reference loop, and the runner of the three modes."""
