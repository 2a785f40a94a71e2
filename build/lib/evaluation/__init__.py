"""Evaluation: the one place env and planner meet (rollouts, metrics, sweeps, reports, demo)."""
