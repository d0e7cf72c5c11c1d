"""The options of the robot path, shared by ``reproduce --robot`` and ``demo-record --robot``.

The click side only: the stages take a :class:`~posedyn_cli.stages.robot_run.RobotOptions`
(built by :func:`robot_settings`, which imports nothing heavy before it is called) and a
confirmation callback (:func:`confirmation`).
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any, TypeVar

import click

from posedyn_cli.commands.options import ranged
from posedyn_cli.errors import ConfigError
from posedyn_cli.ranges import Range

FC = TypeVar("FC", bound=Callable[..., Any])

#: The ranges of the robot path's float options.
LOOKAHEAD_TIME = Range(0.03, 0.2, "s", "ur_rtde's servoL look-ahead range")
SERVO_GAIN = Range(100.0, 2000.0, "1", "ur_rtde's servoL gain range")
WORKSPACE_MARGIN = Range(
    0.0, 0.5, "m", "around the task, inside a UR5e's 0.85 m reach", min_open=True
)
MAX_OVERRUN = Range(1.0, 100.0, "1", "control periods: one late period to a hundred")
DEMO_DURATION = Range(0.0, 3600.0, "s", "a demonstration of at most an hour", min_open=True)
DEMO_PERIOD = Range(0.002, 0.1, "s", "the RTDE rate of an e-series (500 Hz) to 10 Hz")

#: The word typed at the prompt that lets the arm move.
CONFIRM_WORD = "move"

#: The names of the options below, for refusing them without --robot.
ROBOT_ONLY = (
    "dry_run",
    "yes",
    "outer_sensor",
    "servo",
    "lookahead_time",
    "servo_gain",
    "workspace_margin",
    "max_overrun",
    "payload",
)


def robot_options(fn: FC) -> FC:
    """Add ``--robot`` and the options that go with it to a command."""
    decorators = [
        click.option(
            "--robot",
            "robot",
            metavar="ADDR",
            default=None,
            help="Run on a UR e-series at this address through ur_rtde (pip install "
            "posedyn[robot]), or on `posedyn ursim`; see docs/real-robot.md.",
        ),
        click.option(
            "--dry-run",
            is_flag=True,
            default=False,
            help="With --robot: connect, read, check and log what would be commanded; "
            "send no motion command, write nothing.",
        ),
        click.option(
            "--yes",
            is_flag=True,
            default=False,
            help=f"With --robot: let the arm move without the typed '{CONFIRM_WORD}' at the "
            "prompt.",
        ),
        click.option(
            "--outer-sensor",
            metavar="HOST:PORT",
            default=None,
            help="With --robot: S_out streamed over TCP as lines of six numbers (fx fy fz "
            "tx ty tz in {F}); default: the UR's own sensor (single-sensor mode).",
        ),
        click.option(
            "--servo",
            type=click.Choice(("servoL", "speedL")),
            default="servoL",
            help="With --robot: stream poses (servoL) or twists (speedL).",
        ),
        click.option(
            "--lookahead-time",
            type=ranged(LOOKAHEAD_TIME),
            default=0.03,
            help="With --robot: servoL's look-ahead time, s.",
        ),
        click.option(
            "--servo-gain",
            type=ranged(SERVO_GAIN),
            default=2000.0,
            help="With --robot: servoL's proportional gain.",
        ),
        click.option(
            "--workspace-margin",
            type=ranged(WORKSPACE_MARGIN),
            default=0.05,
            help="With --robot: the workspace box is the demo's positions, the start "
            "and approach poses and the arm's pose at connection, grown by this, m.",
        ),
        click.option(
            "--max-overrun",
            type=ranged(MAX_OVERRUN),
            default=3.0,
            help="With --robot: a period whose work takes longer than this many control "
            "periods ends the run (missed deadline).",
        ),
        click.option(
            "--payload",
            metavar="KG[,CX,CY,CZ]",
            default=None,
            help="With --robot: the tool's mass (kg) and centre of gravity in the flange "
            "frame (m) for setPayload; default: as set on the robot.",
        ),
    ]
    for d in reversed(decorators):
        fn = d(fn)
    return fn


def check_robot_only(robot: str | None, values: dict[str, Any]) -> None:
    """Refuse an option of the robot path given without ``--robot`` (ConfigError)."""
    if robot is not None:
        return
    defaults = {"servo": "servoL", "lookahead_time": 0.03, "servo_gain": 2000.0}
    defaults.update(workspace_margin=0.05, max_overrun=3.0)
    for name in ROBOT_ONLY:
        v = values.get(name)
        if v not in (None, False, defaults.get(name)):
            raise ConfigError(f"--{name.replace('_', '-')} needs --robot ADDR")


def parse_payload(text: str | None) -> tuple[float, tuple[float, float, float]] | None:
    """``--payload KG[,CX,CY,CZ]`` as (mass, centre of gravity); ConfigError if malformed."""
    if text is None:
        return None
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) not in (1, 4) or not 0 <= values[0] <= 50:
        raise ConfigError(
            f"--payload: expected KG[,CX,CY,CZ] with 0 <= KG <= 50 (m for the centre of "
            f"gravity), got {text!r}"
        )
    cog = (values[1], values[2], values[3]) if len(values) == 4 else (0.0, 0.0, 0.0)
    return values[0], cog


def robot_settings(robot: str, values: dict[str, Any]) -> Any:
    """The :class:`~posedyn_cli.stages.robot_run.RobotOptions` of the parsed options."""
    from posedyn_cli.robot.ur_robot import ServoSettings
    from posedyn_cli.stages.robot_run import RobotOptions

    return RobotOptions(
        host=robot,
        dry_run=bool(values.get("dry_run")),
        outer_sensor=values.get("outer_sensor"),
        servo=ServoSettings(
            mode=values.get("servo") or "servoL",
            lookahead_time=float(values.get("lookahead_time") or 0.03),
            gain=float(values.get("servo_gain") or 2000.0),
        ),
        workspace_margin=float(values.get("workspace_margin") or 0.05),
        max_overrun=float(values.get("max_overrun") or 3.0),
        payload=parse_payload(values.get("payload")),
    )


def confirmation(yes: bool) -> Callable[[str], bool] | None:
    """What lets the arm move: ``--yes``, or the word typed at a prompt on a terminal
    (None when neither is possible: the stage refuses to move)."""
    if yes:
        return lambda _plan: True
    if not sys.stdin.isatty():
        return None

    def ask(plan: str) -> bool:
        answer = click.prompt(
            f"{plan}. Type '{CONFIRM_WORD}' to go on", default="", show_default=False
        )
        return str(answer).strip() == CONFIRM_WORD

    return ask


__all__ = [
    "CONFIRM_WORD",
    "check_robot_only",
    "confirmation",
    "parse_payload",
    "robot_options",
    "robot_settings",
]
