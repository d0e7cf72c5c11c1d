"""The two small interfaces the layers meet at (they import only numpy).

- :mod:`posedyn_cli.interfaces.robot`: what a controller needs of a robot (the MuJoCo cell
  implements it; a real UR5e over RTDE can), with the frame and wrench-sign conventions.
- :mod:`posedyn_cli.interfaces.planner`: the one step interface of every planner (pose DS,
  DMP, offline playback), which the controllers drive.
"""
