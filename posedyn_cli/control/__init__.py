"""Admittance controllers, motion controllers, the subtask supervisor and the robot interface."""
