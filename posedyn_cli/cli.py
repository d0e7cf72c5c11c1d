"""The ``posedyn`` command: a click group whose subcommands call the pipeline stages.

Errors raised by a stage as :class:`~posedyn_cli.errors.PosedynError` end the command with
a one-line message on stderr and the error's exit code (1 for bad data, 2 for bad usage or
configuration); click's own usage errors exit with 2.
"""

from __future__ import annotations

import importlib
import sys

import click

from posedyn_cli import __version__
from posedyn_cli.errors import PosedynError

#: Modules of ``posedyn_cli.commands`` that each define a click command named ``command``.
COMMAND_MODULES = ("normals", "compare", "fit", "plan", "reproduce", "demo_record", "import_rtde")


class PosedynGroup(click.Group):
    """A click group that turns posedyn errors into one-line messages and exit codes."""

    def invoke(self, ctx: click.Context) -> object:
        try:
            return super().invoke(ctx)
        except click.UsageError as exc:
            # one line, like every other posedyn error (click would print the usage block)
            where = exc.ctx.command_path if exc.ctx is not None else ctx.command_path
            click.echo(f"{where}: error: {exc.format_message()} (see '{where} --help')",
                       err=True)
            sys.exit(2)
        except PosedynError as exc:
            click.echo(f"posedyn: error: {exc}", err=True)
            sys.exit(exc.exit_code)
        except KeyboardInterrupt:
            click.echo("posedyn: interrupted", err=True)
            sys.exit(130)


@click.group(cls=PosedynGroup, context_settings={"help_option_names": ["-h", "--help"],
                                                  "show_default": True})
@click.version_option(__version__, prog_name="posedyn")
def cli() -> None:
    """Teach a position-controlled arm a contact task from a demonstration.

    The stages read and write files; chain them (see the Makefile):

    \b
      demo-record --stage 1 -> normals -> demo-record --stage 2
        -> fit -> plan / reproduce -> compare
    """


for _name in COMMAND_MODULES:
    cli.add_command(importlib.import_module(f"posedyn_cli.commands.{_name}").command)


def main() -> None:
    """Console-script entry point."""
    cli(prog_name="posedyn")
