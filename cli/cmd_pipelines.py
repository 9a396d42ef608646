"""``coast pipelines``: the installed pipeline recipes."""

from __future__ import annotations

import click

from coast_vision.cli._common import echo_json


@click.command("pipelines")
@click.option("--json", "as_json", is_flag=True, help="Print the list as JSON.")
def command(as_json: bool) -> None:
    """List the installed recipes (run one with `coast run NAME SOURCE --out DIR`)."""
    from coast_vision.pipeline import list_recipes

    recipes = list_recipes()
    if as_json:
        echo_json([r.to_dict() for r in recipes])
        return
    if not recipes:
        click.echo("no recipes installed")
        return
    width = max(len(r.name) for r in recipes)
    for r in recipes:
        click.echo(f"{r.name:<{width}}  {r.description}")
        click.echo(f"{'':<{width}}  {r.file}")
