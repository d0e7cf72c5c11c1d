"""Quaternions, frames and wrench transforms (no robot, no simulator)."""
