"""Where S_out comes from on a real arm: a small interface and its two implementations.

The paper's tool has a second F/T sensor S_out between the handle and the tip, which reads
the contact alone (the operator's hand acts above it). The control loop needs its reading
each period as :attr:`~posedyn_cli.interfaces.robot.RobotState.wrench_outer`: the external
wrench on the parts below {F}, in {F}'s axes (the tool axes) about {F}'s origin, N and N·m,
gravity-compensated. Anything with a ``read() -> ndarray (6,)`` of that meaning is an
:class:`OuterSensor`:

* :class:`SocketSensor`: a sensor (or its driver) that streams its readings over TCP, one
  line of six numbers per sample (the format ``posedyn ursim`` serves, docs/ursim.md, and
  that a small bridge from a vendor's driver can serve: docs/real-robot.md). The latest
  complete line is the reading; a stream that stops counts as a lost connection.
* ``None`` (the default of ``--outer-sensor``): the UR's own flange sensor stands in for
  S_out as well, moved to {F} (:class:`~posedyn_cli.robot.ur_robot.UrRobot`). With one
  sensor S_in − S_out is zero, so the operator's wrench cannot be told from the contact:
  the project's single-sensor mode (docs/results/single-sensor.md), whose interaction
  rules need ``[supervisor] interaction_wrench = "inner"``.

:class:`TaredSensor` subtracts a reading taken in free space (the external sensor's
counterpart of ``zeroFtSensor``), so both sensors are zeroed at the same pose.
"""

from __future__ import annotations

import contextlib
import math
import socket
import threading
import time
from typing import Protocol, runtime_checkable

import numpy as np

from posedyn_cli.errors import ConfigError

__all__ = ["OuterSensor", "SensorError", "SocketSensor", "TaredSensor", "parse_sensor_address"]


@runtime_checkable
class OuterSensor(Protocol):
    """An S_out reading: the external wrench below {F}, in {F} about its origin (N, N·m)."""

    def read(self) -> np.ndarray:
        """The latest reading, shape (6,)."""
        ...


class SensorError(RuntimeError):
    """The external sensor's stream stopped or sent something that is not a reading."""


def parse_sensor_address(text: str) -> tuple[str, int]:
    """``HOST:PORT`` of ``--outer-sensor`` as a host and a port.

    Raises
    ------
    ConfigError
        Naming the option and the expected form.
    """
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ConfigError(
            f"--outer-sensor: expected HOST:PORT (e.g. 127.0.0.2:30010), got {text!r}"
        )
    return host, int(port)


class SocketSensor:
    """Readings streamed over TCP as text lines of six numbers (``fx fy fz tx ty tz``,
    separated by spaces or commas, optionally in parentheses as the Robotiq FT 300 stream
    and ``posedyn ursim`` write them: ``( fx , fy , fz , mx , my , mz )``; ``\\n``-terminated).

    A thread keeps the latest complete line; :meth:`read` returns it. The first reading is
    awaited for ``timeout`` s at connection.

    Parameters
    ----------
    host, port : str, int
        Where the stream is served.
    timeout : float
        How long a reading may be missing before :meth:`read` reports the stream lost, s.

    Raises
    ------
    SensorError
        No connection, or no reading within ``timeout``.
    """

    def __init__(self, host: str, port: int, timeout: float = 0.5) -> None:
        self.address = (host, int(port))
        self.timeout = float(timeout)
        try:
            self._sock = socket.create_connection(self.address, timeout=max(timeout, 1.0))
        except OSError as exc:
            raise SensorError(f"outer sensor at {host}:{port}: {exc}") from None
        self._sock.settimeout(0.2)
        self._lock = threading.Lock()
        self._latest: np.ndarray | None = None
        self._stamp = -math.inf
        self._error: str | None = None
        self._closed = False
        self._thread = threading.Thread(target=self._run, name="outer-sensor", daemon=True)
        self._thread.start()
        deadline = time.monotonic() + max(timeout, 1.0)
        while time.monotonic() < deadline:
            with self._lock:
                if self._latest is not None or self._error is not None:
                    break
            time.sleep(0.002)
        self.read()  # raises if nothing came

    def _run(self) -> None:
        buf = b""
        while not self._closed:
            try:
                chunk = self._sock.recv(4096)
            except TimeoutError:
                continue
            except OSError as exc:
                self._fail(f"stream error: {exc}")
                return
            if not chunk:
                self._fail("the stream was closed")
                return
            buf += chunk
            *lines, buf = buf.split(b"\n")
            for line in reversed(lines):
                raw = line.decode("ascii", "replace")
                text = raw.replace("(", " ").replace(")", " ").replace(",", " ").split()
                if not text:
                    continue
                try:
                    values = np.array([float(v) for v in text], dtype=np.float64)
                except ValueError:
                    values = np.empty(0)
                if values.shape != (6,) or not np.all(np.isfinite(values)):
                    self._fail(f"not a reading of six numbers: {line[:80]!r}")
                    return
                with self._lock:
                    self._latest, self._stamp = values, time.monotonic()
                break

    def _fail(self, reason: str) -> None:
        with self._lock:
            self._error = reason

    def read(self) -> np.ndarray:
        """The latest reading.

        Raises
        ------
        SensorError
            The stream failed, or sent nothing for ``timeout`` s.
        """
        with self._lock:
            latest, stamp, error = self._latest, self._stamp, self._error
        where = f"outer sensor at {self.address[0]}:{self.address[1]}"
        if error is not None:
            raise SensorError(f"{where}: {error}")
        age = time.monotonic() - stamp
        if latest is None or age > self.timeout:
            raise SensorError(f"{where}: no reading for {min(age, 1e9):.3f} s")
        return latest.copy()

    def close(self) -> None:
        """Stop the thread and close the connection."""
        self._closed = True
        with contextlib.suppress(OSError):
            self._sock.close()
        self._thread.join(timeout=1.0)


class TaredSensor:
    """Another sensor less the reading it gave when :meth:`tare` was called."""

    def __init__(self, sensor: OuterSensor) -> None:
        self.sensor = sensor
        self.bias = np.zeros(6)

    def tare(self, samples: int = 1) -> np.ndarray:
        """Take the bias as the mean of ``samples`` readings; returns it."""
        self.bias = np.mean([self.sensor.read() for _ in range(max(1, samples))], axis=0)
        return self.bias.copy()

    def read(self) -> np.ndarray:
        """The reading less the bias."""
        return np.asarray(self.sensor.read(), dtype=np.float64) - self.bias
