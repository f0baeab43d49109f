"""Control laws built from a partition: the RLC law (eqs. 11, 12, 17, 20, 34), the baselines, the online loop."""
