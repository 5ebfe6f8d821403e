"""``lpopt scenarios``: list the built-in scenarios, or every default."""

from __future__ import annotations

import click

from .._io import set_quiet
from ..config import default_rows, describe_defaults
from ..scenario import SECTION_TYPES, list_scenarios
from . import emit_json, main
from ._options import json_option

__all__ = ["scenarios_cmd"]


@main.command("scenarios")
@click.option("--defaults", is_flag=True,
              help="Print every scenario key with its default, unit and source instead.")
@json_option
def scenarios_cmd(defaults: bool, as_json: bool) -> None:
    """List the built-in scenarios (name, description, TOML path), or every default."""
    if defaults:
        if as_json:
            set_quiet(True)
            emit_json({"defaults": default_rows(SECTION_TYPES)})
        else:
            click.echo(describe_defaults(SECTION_TYPES))
        return
    items = list_scenarios()
    if as_json:
        set_quiet(True)
        emit_json({"scenarios": items})
        return
    width = max((len(s["name"]) for s in items), default=4)
    for s in items:
        click.echo(f"{s['name']:<{width}}  {s['description']}\n{'':<{width}}  {s['path']}")
