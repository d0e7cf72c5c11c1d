"""``posedyn ursim``: a UR e-series controller served by the MuJoCo cell, for ur_rtde.

:class:`UrSim` is the emulator (:mod:`posedyn_cli.ursim.server`); :class:`UrSimProcess`
runs ``posedyn ursim`` in a subprocess for a client in Python
(:mod:`posedyn_cli.ursim.process`). The modules, one job each:
:mod:`~posedyn_cli.ursim.protocol` (the RTDE wire format and the controller's codes),
:mod:`~posedyn_cli.ursim.rtde_server`, :mod:`~posedyn_cli.ursim.dashboard`,
:mod:`~posedyn_cli.ursim.script_port` and :mod:`~posedyn_cli.ursim.control_script`
(ur_rtde's control script emulated), :mod:`~posedyn_cli.ursim.arm` (the cell moved by UR
motion commands), :mod:`~posedyn_cli.ursim.ft_stream` (the external sensor S_out),
:mod:`~posedyn_cli.ursim.faults`, :mod:`~posedyn_cli.ursim.hands` (the simulated
operator), :mod:`~posedyn_cli.ursim.outputs` (every RTDE output's value). See
``docs/ursim.md``.
"""

from __future__ import annotations

from typing import Any

__all__ = ["FaultPlan", "UrSim", "UrSimProcess"]


def __getattr__(name: str) -> Any:
    if name == "UrSim":
        from posedyn_cli.ursim.server import UrSim

        return UrSim
    if name == "UrSimProcess":
        from posedyn_cli.ursim.process import UrSimProcess

        return UrSimProcess
    if name == "FaultPlan":
        from posedyn_cli.ursim.faults import FaultPlan

        return FaultPlan
    raise AttributeError(name)
