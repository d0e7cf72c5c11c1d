"""Rerun logging of runs."""
