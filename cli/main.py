"""Entry point of the ``coast`` console script."""

from __future__ import annotations

import importlib
import pkgutil
import sys

import click

from coast_vision.errors import CoastError


class CoastGroup(click.Group):
    """A click group that turns every :class:`CoastError` into exit code 1 with its message."""

    def invoke(self, ctx: click.Context):
        try:
            return super().invoke(ctx)
        except CoastError as exc:
            click.echo(f"error: {exc}", err=True)
            ctx.exit(1)


def _print_version(ctx: click.Context, _param: click.Parameter, value: bool) -> None:
    # the version is looked up only when asked for (importlib.metadata costs about 25 ms at
    # every start, and each batch worker imports this module again)
    if not value or ctx.resilient_parsing:
        return
    import coast_vision

    click.echo(f"coast, version {coast_vision.__version__}")
    ctx.exit()


@click.group(cls=CoastGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--version", is_flag=True, expose_value=False, is_eager=True,
              callback=_print_version, help="Show the version and exit.")
def cli() -> None:
    """coast-vision: C-arm frames to follow-the-leader plans for the COAST guidewire robot.

    Pixel coordinates are (x, y) with y down. Lengths in mm, curvature in 1/m, angles in degrees.
    """


def _register_commands(group: click.Group) -> None:
    package = importlib.import_module("coast_vision.cli")
    for info in sorted(pkgutil.iter_modules(package.__path__), key=lambda m: m.name):
        if not info.name.startswith("cmd_"):
            continue
        module = importlib.import_module(f"coast_vision.cli.{info.name}")
        command = getattr(module, "command", None)
        if isinstance(command, click.Command):
            group.add_command(command)


_register_commands(cli)


def _terminate(signum: int, _frame) -> None:
    """SIGTERM (``kill``, a job scheduler's time limit) ends the command as Ctrl-C does: the
    work in progress unwinds, so that its temporary files and folders are removed (a batch
    killed so left its hidden temporary output folder, 8 MB, which later runs kept)."""
    raise SystemExit(128 + signum)


def main(argv: list[str] | None = None) -> None:
    """Run the CLI (``coast``)."""
    import signal
    import threading

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _terminate)
    cli.main(args=argv, prog_name="coast", standalone_mode=True)


if __name__ == "__main__":  # pragma: no cover
    main(sys.argv[1:])
