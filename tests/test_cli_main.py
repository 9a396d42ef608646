"""The click group: version, help, and CoastError mapped to exit 1 without a traceback."""

from __future__ import annotations

import click
from click.testing import CliRunner

import coast_vision
from coast_vision.cli.main import CoastGroup, cli
from coast_vision.errors import NoVesselFound


def test_version_and_help():
    r = CliRunner().invoke(cli, ["--version"])
    assert r.exit_code == 0 and coast_vision.__version__ in r.output
    r = CliRunner().invoke(cli, ["--help"])
    assert r.exit_code == 0 and "Usage" in r.output


def test_coast_error_becomes_exit_1_with_message():
    @click.group(cls=CoastGroup)
    def g():
        pass

    @g.command()
    def boom():
        raise NoVesselFound("no vessel: 0 edge chains longer than 40 px; try --roi")

    r = CliRunner().invoke(g, ["boom"])
    assert r.exit_code == 1
    assert "error: no vessel: 0 edge chains" in r.output
    assert "Traceback" not in r.output


def test_bad_option_is_exit_2():
    r = CliRunner().invoke(cli, ["--no-such-option"])
    assert r.exit_code == 2
