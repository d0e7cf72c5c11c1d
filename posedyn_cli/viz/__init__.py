"""Rerun logging of runs and the paper's figures (matplotlib)."""
