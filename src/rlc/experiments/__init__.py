"""Experiments: TOML configs (validated), execution with saved results, figures and a report."""
