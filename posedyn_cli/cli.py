"""The ``posedyn`` command: a click group whose subcommands call the pipeline stages.

Errors raised by a stage as :class:`~posedyn_cli.errors.PosedynError` end the command with
a one-line message on stderr and the error's exit code (1 for bad data, 2 for bad usage or
configuration); click's own usage errors exit with 2.

SIGINT and SIGTERM end a command with one line (``posedyn: interrupted`` /
``posedyn: terminated``) and exit code 130 / 143, whatever the code was doing when the
signal came (a numba kernel turns the interrupt into a ``SystemError``; that too counts as
interrupted). The signal unwinds the stack, so temporary outputs are removed and worker
pools terminated; a rename that puts a finished output in place completes first.
"""

from __future__ import annotations

import importlib
import signal
import sys
from types import FrameType
from typing import NoReturn

import click

from posedyn_cli import __version__
from posedyn_cli.errors import PosedynError
from posedyn_cli.io.atomic import defer_if_critical

#: The subcommands: module of ``posedyn_cli.commands`` (defining a click command named
#: ``command``) and the one-line summary ``posedyn --help`` lists. The summaries live here so
#: that listing them imports no subcommand.
COMMANDS = {
    "compare": "Tabulate reproduce runs (mean ± sd per planner and scenario).",
    "demo_record": "Record demonstration 1 or 2 in the simulated UR5e cell.",
    "figures": "Draw the paper's figures from runs and plans (PNG, SVG).",
    "fit": "Fit a pose DS (or the DMP baseline) to a demonstration.",
    "import_rtde": "Convert a UR recording (record.py or ur_rtde) to a demo trajectory.",
    "import_table": "Convert any arm's recording (CSV/Parquet table + column map) to a demo.",
    "init_pipeline": "Write a pipeline TOML for your own cell from a recording and mold STL.",
    "mold": "Build a mold STL from a recording's contact trace (no CAD needed).",
    "normals": "Build the reference trajectory: demo positions, mold normals.",
    "plan": "Roll a model's planner out kinematically (Fig. 7).",
    "register": "Estimate the mold's pose in {B} from a recording's contact samples.",
    "reproduce": "Run a planner in the simulated cell under a scenario.",
    "reproduce_batch": "Run several reproduce rows (planner x scenario) in one worker pool.",
    "sweep": "Run reproduce over a design of pipeline keys x seeds on a Dask cluster.",
    "ursim": "Serve a UR controller (RTDE, dashboard, script port) driven by the MuJoCo cell.",
}
COMMAND_MODULES = tuple(COMMANDS)


class PosedynGroup(click.Group):
    """A click group that turns posedyn errors into one-line messages and exit codes.

    The subcommands' modules are imported when a subcommand is looked up, not with this
    module (``posedyn --help`` lists them from :data:`COMMANDS` without importing any), and
    each command module imports its stage inside the command's body, so ``CMD --help``
    stays light too. ``main`` installs the signal handlers before the (slow) imports of
    numpy, MuJoCo and numba, so an early Ctrl-C also ends with one line.
    """

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(n.replace("_", "-") for n in COMMAND_MODULES)

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        module = cmd_name.replace("-", "_")
        if module not in COMMAND_MODULES:
            return None
        command: click.Command = importlib.import_module(f"posedyn_cli.commands.{module}").command
        command.short_help = COMMANDS[module]
        return command

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        """List the subcommands with their summaries, without importing them."""
        rows = [(n, COMMANDS[n.replace("-", "_")]) for n in self.list_commands(ctx)]
        with formatter.section("Commands"):
            formatter.write_dl(rows)

    def invoke(self, ctx: click.Context) -> object:
        try:
            return self._invoke(ctx)
        except BaseException as exc:
            if not _received and not isinstance(exc, KeyboardInterrupt):
                raise
            _exit_interrupted()

    def _invoke(self, ctx: click.Context) -> object:
        try:
            return super().invoke(ctx)
        except click.UsageError as exc:
            # one line, like every other posedyn error (click would print the usage block)
            where = exc.ctx.command_path if exc.ctx is not None else ctx.command_path
            click.echo(f"{where}: error: {exc.format_message()} (see '{where} --help')", err=True)
            sys.exit(2)
        except PosedynError as exc:
            click.echo(f"posedyn: error: {exc}", err=True)
            sys.exit(exc.exit_code)


@click.group(
    cls=PosedynGroup, context_settings={"help_option_names": ["-h", "--help"], "show_default": True}
)
@click.version_option(__version__, prog_name="posedyn")
def cli() -> None:
    """Teach a position-controlled arm a contact task from a demonstration.

    The stages read and write files; chain them (see the Makefile):

    \b
      demo-record --stage 1 -> normals -> demo-record --stage 2
        -> fit -> plan / reproduce -> compare
    """


#: The signals received so far (the first one decides the exit code).
_received: list[int] = []
#: Set when the KeyboardInterrupt of a signal was swallowed (raised inside a ``__del__``):
#: the handler then raises it once more.
_raise_again: list[bool] = []


def _exit_interrupted() -> NoReturn:
    """One line and exit 128 + the signal (SIGINT when no handler saw one)."""
    sig = _received[0] if _received else signal.SIGINT
    click.echo(f"posedyn: {'terminated' if sig == signal.SIGTERM else 'interrupted'}", err=True)
    sys.exit(128 + int(sig))


def _on_signal(signum: int, frame: FrameType | None) -> None:
    if _received and not _raise_again:  # already unwinding: let the clean-up finish
        return
    if not _received:
        _received.append(signum)
    _raise_again.clear()
    if not defer_if_critical(KeyboardInterrupt()):
        raise KeyboardInterrupt


def _on_unraisable(unraisable: sys.UnraisableHookArgs) -> None:
    exc_type = unraisable.exc_type
    if _received and exc_type is not None and issubclass(exc_type, KeyboardInterrupt):
        # the interrupt hit a finaliser, which cannot raise: deliver it again, quietly
        _raise_again.append(True)
        signal.raise_signal(_received[0])
        return
    sys.__unraisablehook__(unraisable)


def main() -> None:
    """Console-script entry point."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _on_signal)
    sys.unraisablehook = _on_unraisable
    try:
        cli(prog_name="posedyn")
    except KeyboardInterrupt:  # before or after a subcommand ran (imports, click's set-up)
        _exit_interrupted()
    finally:
        # the command has ended (its outputs are in place or removed): a late signal
        # must not turn a finished command into a death by signal during shutdown
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, signal.SIG_IGN)
