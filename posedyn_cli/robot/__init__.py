"""A UR e-series arm over ur_rtde, behind :class:`posedyn_cli.interfaces.robot.Robot`.

The package sits beside :mod:`posedyn_cli.sim`: the controllers and planners run on it
unchanged, and it imports only ``interfaces``, ``geometry``, ``io``, ``config`` and
``errors`` (``tests/test_import_graph.py``). ur_rtde is imported only when a robot is
connected (:mod:`~posedyn_cli.robot.client`; ``pip install posedyn[robot]``).

* :mod:`~posedyn_cli.robot.frames`: UR's pose vectors and TCP wrench in the project's frames;
* :mod:`~posedyn_cli.robot.limits`: the workspace, speed and force limits of every command;
* :mod:`~posedyn_cli.robot.sensors`: S_out, an external sensor streamed over a socket, or
  the UR's own;
* :mod:`~posedyn_cli.robot.ur_robot`: :class:`~posedyn_cli.robot.ur_robot.UrRobot`, the
  period, the stop rules, the watchdog;
* :mod:`~posedyn_cli.robot.motion`: the moves before the task (approach, touch-down).

The stages ``reproduce --robot`` (:mod:`posedyn_cli.stages.robot_run`) and ``demo-record
--robot`` (:mod:`posedyn_cli.stages.robot_demo`) drive it; docs/real-robot.md is the
walkthrough.
"""
