"""Neutral physics shared by truth (plants), knowledge (partitions), baselines and robot models."""
