"""The ur_rtde client objects, imported only when a robot is used.

ur_rtde (SDU Robotics, PyPI ``ur-rtde``) is the optional extra ``robot`` of posedyn
(``pip install posedyn[robot]``): ``posedyn --help`` and every simulated stage run without
it. :func:`connect` opens the two RTDE interfaces (the control interface uploads ur_rtde's
control script through the script port and talks to it through RTDE registers; the receive
interface streams the robot's state at the RTDE frequency, 500 Hz on an e-series).
"""

from __future__ import annotations

import contextlib
import importlib
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from posedyn_cli.errors import ConfigError, DataError

__all__ = ["INSTALL_HINT", "UrLink", "call_with_timeout", "connect", "import_ur_rtde"]

#: The one line a missing ur_rtde is reported with.
INSTALL_HINT = "the robot path needs ur_rtde: pip install posedyn[robot]"
#: The RTDE receive frequency of a UR e-series, Hz.
RTDE_FREQUENCY = 500.0


def import_ur_rtde() -> tuple[Any, Any]:
    """The ``rtde_control`` and ``rtde_receive`` modules.

    Raises
    ------
    ConfigError
        ur_rtde is not installed (one line naming ``pip install posedyn[robot]``).
    """
    try:
        control = importlib.import_module("rtde_control")
        receive = importlib.import_module("rtde_receive")
    except ImportError:
        raise ConfigError(INSTALL_HINT) from None
    return control, receive


def call_with_timeout(fn: Callable[[], Any], timeout: float) -> bool:
    """Call ``fn`` in a daemon thread and wait at most ``timeout`` s; True if it returned.

    ur_rtde's synchronous commands wait for the control script's answer; on a link that
    died under them they can wait for ever. A stop must never hang the process: if it
    does not return, the robot's watchdog stops the arm. Its exceptions are swallowed
    for the same reason.
    """
    done = threading.Event()

    def run() -> None:
        with contextlib.suppress(Exception):
            fn()
        done.set()

    threading.Thread(target=run, name="ur-stop", daemon=True).start()
    return done.wait(timeout)


@dataclass
class UrLink:
    """The two open interfaces of one robot.

    Attributes
    ----------
    host : str
        The robot's address.
    control : object
        ``rtde_control.RTDEControlInterface`` (or a stand-in with its methods).
    receive : object
        ``rtde_receive.RTDEReceiveInterface``.
    """

    host: str
    control: Any
    receive: Any

    def close(self) -> None:
        """Stop ur_rtde's control script and close both interfaces, each call left after
        a timeout and its errors ignored (the link may already be gone)."""
        control, receive = self.control, self.receive
        try:
            alive = bool(control.isConnected())
        except Exception:  # noqa: BLE001
            alive = False
        if alive:
            call_with_timeout(lambda: control.stopScript(), 2.0)
        call_with_timeout(lambda: control.disconnect(), 2.0)
        call_with_timeout(lambda: receive.disconnect(), 2.0)


def connect(host: str, period: float) -> UrLink:
    """Open the control and receive interfaces of the robot at ``host``.

    Parameters
    ----------
    host : str
        IP address or name of the UR controller (or of ``posedyn ursim``).
    period : float
        The control period, s: the control interface runs at ``1 / period`` (ur_rtde's
        ``waitPeriod`` waits for one period of its interface's frequency), the receive
        interface at the RTDE rate, 500 Hz.

    Raises
    ------
    ConfigError
        ur_rtde is missing.
    DataError
        The robot cannot be reached or refuses the connection (the message names the host).
    """
    rtde_control, rtde_receive = import_ur_rtde()
    try:
        receive = rtde_receive.RTDEReceiveInterface(host, RTDE_FREQUENCY)
    except Exception as exc:  # noqa: BLE001  (ur_rtde raises RuntimeError or its own)
        raise DataError(f"--robot {host}: cannot open the RTDE receive interface ({exc})") from None
    try:
        control = rtde_control.RTDEControlInterface(host, min(1.0 / period, RTDE_FREQUENCY))
    except Exception as exc:  # noqa: BLE001
        with contextlib.suppress(Exception):
            receive.disconnect()
        raise DataError(
            f"--robot {host}: cannot open the RTDE control interface ({exc}); is the robot "
            "in remote control mode, powered and its brakes released?"
        ) from None
    return UrLink(host, control, receive)
