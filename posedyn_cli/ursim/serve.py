"""What ``posedyn ursim`` runs: check the options, serve, report."""

from __future__ import annotations

import ipaddress
import sys
from pathlib import Path

from posedyn_cli.errors import ConfigError
from posedyn_cli.io.atomic import check_writable_target
from posedyn_cli.ursim.faults import FaultPlan


def check_host(host: str) -> str:
    """The address if it is an IPv4 loopback address (127.x.y.z), else ConfigError: the
    emulator never serves where a real controller could be expected."""
    try:
        ip = ipaddress.IPv4Address(host)
    except ValueError:
        raise ConfigError(f"--host must be an IPv4 address 127.x.y.z, got {host!r}") from None
    if not ip.is_loopback:
        raise ConfigError(
            f"--host must be a loopback address 127.x.y.z (the emulator serves no network), "
            f"got {host}"
        )
    return str(ip)


def serve(
    pipeline: Path,
    host: str,
    seed: int = 0,
    hand: str = "none",
    start: str | None = None,
    demo: Path | None = None,
    reference: Path | None = None,
    duration: float | None = None,
    faults: FaultPlan | None = None,
    powered_off: bool = False,
    ft_port: int = 63351,
    ft_rate: float = 500.0,
    stats: Path | None = None,
) -> dict:
    """Serve until interrupted or ``duration`` s of controller time; print the ready line
    on stdout, the timing summary on stderr; write ``stats`` (JSON) on the way out, also
    when interrupted.

    Raises
    ------
    ConfigError
        A bad option or pipeline table, or an address the emulator cannot serve on.
    DataError
        An unreadable demo or reference file.
    """
    from posedyn_cli.ursim.server import UrSim

    host = check_host(host)
    if stats is not None:
        check_writable_target(Path(stats))
    sim = UrSim(
        pipeline,
        host,
        seed=seed,
        hand=hand,
        start=start,
        demo=demo,
        reference=reference,
        faults=faults,
        powered_off=powered_off,
        ft_port=ft_port,
        ft_rate=ft_rate,
    )
    try:
        summary = sim.run(duration, on_ready=lambda line: print(line, flush=True))
    finally:
        s = sim.summary()
        step = s["step_ms"]
        print(
            f"ursim: {s['cycles']} periods, step {step['mean']:.3f} ms mean, "
            f"{step['p99']:.3f} ms p99, {step['max']:.3f} ms max of {step['period']:g} ms; "
            f"{s['overruns']} overruns, slip {s['slip_ms']:.1f} ms; "
            f"{s['motion_commands']} motion commands",
            file=sys.stderr,
            flush=True,
        )
        if stats is not None:
            sim.write_summary(stats)
    return summary
