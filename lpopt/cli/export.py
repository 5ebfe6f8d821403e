"""``lpopt export``: a placement as an installer or a ROS node wants it."""

from __future__ import annotations

import json
import math
from pathlib import Path

import click

from .._io import atomic_files, first_line_is, guard_output, set_quiet
from ..errors import InputError
from ..markers import (
    ARUCO_DICTIONARIES,
    EXPORT_CSV_HEADER,
    YAML_FIRST_LINE,
    check_aruco_dict,
    is_geojson_export,
    marker_table,
    markers_csv,
    markers_geojson,
    markers_yaml,
)
from ..plotting import install_sheet, is_figure_file, write_pages
from ..provenance import meta_dict, meta_path
from ..scenario import build_environment, scenario_input_files
from . import emit_json, main
from ._options import force_option, json_option
from ._markers import placement_markers, placement_scenario

__all__ = ["export_cmd"]

#: Format -> the suffixes its output may have.
FORMATS = {"csv": (".csv",), "geojson": (".geojson", ".json"), "yaml": (".yaml", ".yml"),
           "sheet": (".pdf",)}


def _format_of(fmt: str | None, out: str) -> str:
    if fmt is not None:
        return fmt
    suffix = Path(out).suffix.lower()
    for name, suffixes in FORMATS.items():
        if suffix in suffixes:
            return name
    raise InputError(f"--out {out}: cannot tell the format from {suffix or 'no suffix'!r}; "
                     f"pass --format ({', '.join(FORMATS)})")


#: Largest |--z| [m]: a marker on the floor, a wall or a ceiling of the floor it maps.
MAX_Z_M = 100.0

#: Placement statuses whose markers do not meet what was asked (``lpopt place`` exit 4):
#: every export of such a placement says so.
_FAILED = {"NOT_FOUND": "no safe cover factor was found (place --miss-prob); these are the "
                        "best markers tried, not a safe placement",
           "NOT_CERTIFIED": "the --guarantee was not certified within --max-rounds; these "
                            "markers hold on the sample, not for the building"}


def placement_warning(placement, meta: dict) -> str | None:
    """The warning every export of ``placement`` carries when its sidecar's status is
    NOT_FOUND or NOT_CERTIFIED; None otherwise."""
    status = (meta or {}).get("status")
    if status not in _FAILED:
        return None
    return f"placement {placement} is marked {status}: {_FAILED[status]}"


def _same_kind(fmt: str):
    if fmt == "csv":
        return lambda p: first_line_is(p, EXPORT_CSV_HEADER) or (
            open(p, encoding="utf-8", errors="replace").readline().startswith(
                EXPORT_CSV_HEADER + ",aruco_dict"))
    if fmt == "geojson":
        return is_geojson_export
    if fmt == "yaml":
        return lambda p: first_line_is(p, YAML_FIRST_LINE)
    return is_figure_file


@main.command("export")
@click.argument("scenario")
@click.argument("placement", type=click.Path(dir_okay=False))
@click.option("--format", "fmt", type=click.Choice(list(FORMATS)), default=None,
              help="csv: one row per marker; geojson: a FeatureCollection of points (map "
                   "metres); yaml: a list of landmark poses (id, frame_id, position, "
                   "orientation) for a ROS node; sheet: a printable PDF, the plan with the "
                   "marker IDs and the table. Default: from the --out suffix.")
@click.option("--out", "out", required=True, type=click.Path(dir_okay=False),
              help="File to write (.csv, .geojson/.json, .yaml/.yml, .pdf).")
@click.option("--aruco-dict", "aruco_dict", default=None, metavar="NAME",
              help="Aruco dictionary of the markers (OpenCV name, e.g. DICT_4X4_50): marker i "
                   "gets Aruco ID i; refused when the dictionary holds fewer markers. One of "
                   + ", ".join(ARUCO_DICTIONARIES) + ".")
@click.option("--frame-id", default="map", show_default=True,
              help="frame_id of the YAML poses.")
@click.option("--z", "z_m", type=float, default=0.0, show_default=True,
              help="Height of the markers in the YAML poses [m] (0: on the floor).")
@click.option("--rows-per-page", type=click.IntRange(min=5, max=60), default=40,
              show_default=True, help="Table rows per page of the install sheet.")
@click.option("--rgbd/--no-rgbd", default=None,
              help="Sensors of the scenario (default: as the placement was made); they do not "
                   "change the export, only which scenario the sidecar names.")
@force_option()
@json_option
def export_cmd(scenario, placement, fmt, out, aruco_dict, frame_id, z_m, rows_per_page, rgbd,
               force, as_json):
    """Export the markers of PLACEMENT (a placement CSV of SCENARIO) for installing them.

    Every format carries, per marker: its ID (the row of the placement file, 0-based), the
    map-frame position [m], the room it is in, the nearest wall and the distance to it, and
    with --aruco-dict the dictionary and Aruco ID. A ``.meta.json`` sidecar records the
    scenario and the placement.
    """
    set_quiet(as_json)
    if not math.isfinite(z_m) or abs(z_m) > MAX_Z_M:
        raise InputError(f"--z: the marker height must be a finite number within "
                         f"{MAX_Z_M:g} m of the floor [m], got {z_m!r}")
    fmt = _format_of(fmt, out)
    scen, meta = placement_scenario(scenario, placement, rgbd)
    guard_output(out, suffixes=FORMATS[fmt],
                 inputs=[*scenario_input_files(scen), placement, meta_path(placement)],
                 same_kind=_same_kind(fmt), force=force)
    if not Path(placement).is_file():
        raise InputError(f"placement file {placement}: no such file")
    env = build_environment(scen)
    xy, cand = placement_markers(placement, env)
    check_aruco_dict(aruco_dict, len(xy))
    table = marker_table(env.plan, xy, candidates=cand, aruco_dict=aruco_dict)
    info = {"scenario": scen.name, "placement": str(placement), "n_markers": len(table),
            "aruco_dict": aruco_dict}
    warning = placement_warning(placement, meta)
    if warning is not None:
        info.update(placement_status=meta["status"], warning=warning)
    record = json.dumps(meta_dict(scenario=scen.to_dict(), placement=str(placement),
                                  placement_meta=meta or None, format=fmt,
                                  aruco_dict=aruco_dict, frame_id=frame_id, z_m=z_m,
                                  n_markers=len(table),
                                  **({"warning": warning} if warning else {})),
                        indent=2, sort_keys=True, default=str)
    n_pages = None
    with atomic_files(out, meta_path(out)) as (tmp, tmp_meta):
        if fmt == "csv":
            Path(tmp).write_text(markers_csv(table), encoding="utf-8")
        elif fmt == "geojson":
            Path(tmp).write_text(json.dumps(markers_geojson(table, info=info), indent=1),
                                 encoding="utf-8")
        elif fmt == "yaml":
            Path(tmp).write_text(markers_yaml(
                table, frame_id=frame_id, z_m=z_m,
                comment=f"scenario {scen.name}, placement {placement}, {len(table)} markers"
                        + (f", Aruco {aruco_dict}" if aruco_dict else "")
                        + (f"\nWARNING: {warning}" if warning else "")), encoding="utf-8")
        else:
            title = f"{scen.name} ({Path(placement).name})"
            if warning:
                title = f"{meta['status']}, not a safe placement: {title}"
            pages = install_sheet(env, table, title=title,
                                  rows_per_page=rows_per_page)
            write_pages(pages, tmp)
            n_pages = len(pages)
        Path(tmp_meta).write_text(record)
    summary = {"out": str(out), "format": fmt, "n_markers": len(table),
               "aruco_dict": aruco_dict, "n_pages": n_pages,
               "n_outside_rooms": int((table["room"] == "").sum()),
               "min_wall_distance_m": float(table["wall_distance_m"].min()) if len(table)
               else None}
    if warning:
        summary.update(placement_status=meta["status"], warning=warning)
        click.echo(f"warning: {warning}", err=True)
    if as_json:
        emit_json(summary)
    else:
        click.echo(f"wrote {out}: {len(table)} markers as {fmt}"
                   + (f" ({n_pages} pages)" if n_pages else "")
                   + (f", Aruco {aruco_dict} IDs 0..{len(table) - 1}" if aruco_dict else ""))
