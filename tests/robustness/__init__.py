"""Robustness under faults and bad input (issue 9)."""
