"""``lpopt generate``: write a synthetic office, mall or terminal as GeoJSON."""

from __future__ import annotations

import time
from pathlib import Path

import click

from .._io import guard_output, set_quiet
from ..config import CameraConfig, PlacementConfig
from ..geometry import candidate_grid, save_geojson
from ..geometry.generate import generate_plan
from . import emit_json, main
from ._options import force_option, json_option, seed_option

__all__ = ["generate_cmd"]


def _written_by_lpopt(path) -> bool:
    """A GeoJSON that lpopt's writer made (it lists every wall), not a hand-drawn plan."""
    try:
        head = Path(path).read_text(errors="replace")[:4096]
    except OSError:
        return False
    return '"walls": "listed"' in head


@main.command("generate")
@click.argument("family", type=click.Choice(["office", "mall", "terminal"]))
@click.option("--size", "size_m2", type=float, default=2000.0, show_default=True,
              help="Target gross floor area [m^2] (200-200000); with the default candidate "
                   "grid about 1.0-1.5 candidates per m^2.")
@seed_option(0, "the layout (the same seed writes the same bytes)")
@click.option("--out", "out", required=True, type=click.Path(dir_okay=False),
              help="Output GeoJSON file (walls listed, rooms named).")
@click.option("--min-wall-length", "min_wall_length_m", type=click.FloatRange(min=0),
              default=0.3, show_default=True,
              help="Boundary pieces shorter than this are left out of the walls [m] (the "
                   "[floorplan] min_wall_length_m default, so the file and kind = "
                   "\"generated\" give the same walls).")
@click.option("--candidates/--no-candidates", default=True, show_default=True,
              help="Count the default candidate grid (square, default camera, 0.2 m margin).")
@force_option()
@json_option
def generate_cmd(family: str, size_m2: float, seed: int, out: str, min_wall_length_m: float,
                 candidates: bool, force: bool, as_json: bool) -> None:
    """Generate a FAMILY building (office, mall, terminal) and write it to --out.

    The file loads with ``[floorplan] kind = "geojson"``; ``kind = "generated"`` with the
    same family, size_m2 and seed builds the same plan without a file.
    """

    if as_json:
        set_quiet(True)
    guard_output(out, suffixes=(".geojson", ".json"), same_kind=_written_by_lpopt, force=force)
    t0 = time.perf_counter()
    plan = generate_plan(family, size_m2, seed, min_wall_length_m=min_wall_length_m)
    build_s = time.perf_counter() - t0
    save_geojson(out, plan)
    summary = {**plan.summary(), "family": family, "size_m2": size_m2, "seed": seed,
               "n_doors": plan.meta["n_doors"], "n_obstacles": plan.meta["n_obstacles"],
               "out": str(out), "build_runtime_s": round(build_s, 3)}
    if candidates:

        placement = PlacementConfig()
        t1 = time.perf_counter()
        cands = candidate_grid(plan, CameraConfig(), grid=placement.grid,
                               wall_margin_m=placement.wall_margin_m)
        summary["n_candidates"] = int(len(cands))
        summary["candidates_runtime_s"] = round(time.perf_counter() - t1, 3)
    if as_json:
        emit_json(summary)
    else:
        cand = f", {summary['n_candidates']} candidates" if candidates else ""
        click.echo(f"wrote {out}: {family}, {summary['free_area_m2']:.0f} m^2 free, "
                   f"{summary['n_rooms']} rooms, {summary['n_doors']} doors, "
                   f"{summary['n_walls']} walls{cand}, built in {build_s:.2f} s")
