"""Configuration dataclasses: one per section of the scenario TOML.

Every field has a documented default and a source (``field(metadata=...)``); every value is
validated at construction, so a bad value is an :class:`~lpopt.errors.InputError` naming the
section, key, requirement and value. Every numeric key has a range (``lo``/``hi`` of its
field, :func:`value_range`; ``lpopt scenarios --defaults`` prints it) chosen so that a value
inside it is physically sensible and cannot overflow, hang or exhaust memory, and a value
outside it is refused before any work; the field's ``source`` says why. Lengths are metres,
angles in the TOML are degrees, times seconds. :func:`section_from_mapping` builds a section from a TOML table and rejects
unknown keys by name.

The defaults describe the FriWalk (a Trionic Walker 12er with encoders on the rear wheels, a
floor-looking camera reading Aruco codes, and a front Orbbec Astra RGB-D camera); see the
``source`` of each field. ``lpopt scenarios --defaults`` prints them.
"""

from __future__ import annotations

import dataclasses
import math
import re
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from typing import Any, Mapping

from .errors import InputError

__all__ = [
    "RobotConfig",
    "NoiseConfig",
    "CameraConfig",
    "RgbdConfig",
    "PlacementConfig",
    "section_from_mapping",
    "describe_defaults",
    "value_range",
    "CALIBRATION_FILE",
]

#: The calibrated values (``[placement] xi_m``, ``[rgbd] far_m``) and their provenance, in the
#: package's data folder; ``experiments/calibrate.py --write`` rewrites it.
CALIBRATION_FILE = "calibration.toml"


def _load_calibration() -> dict:
    text = resources.files("lpopt").joinpath("data", CALIBRATION_FILE).read_text()
    return tomllib.loads(text)


_CAL = _load_calibration()


#: Range of every noise and sensor standard deviation, in the field's own unit (m, rad,
#: m/s^2, rad/s^2; degrees up to a half turn). Outside it the covariances under- or overflow
#: in float64 (variances of 1e-600 or 1e600) and the EKF fails inside scipy instead of here.
_SIGMA_LO = 1e-9
_SIGMA_HI = 1e3
_SIGMA_DEG_HI = 180.0

#: Range of a wheel diameter [m]: from a 1 cm caster to a 5 m drum. Outside it the encoder
#: model's Jacobian (wheel radius over interaxle) under- or overflows and the EKF's matrices
#: become singular (numpy LinAlgError at 1e-300 or 1e308).
_WHEEL_LO, _WHEEL_HI = 0.01, 5.0
#: Range of the distance between the encoder wheels [m]: 5 cm (a toy robot) to 10 m (a
#: vehicle); 1e-300 or 1e308 make the heading rate from the encoders 1e300 or 1e-300.
_AXLE_LO, _AXLE_HI = 0.05, 10.0
#: Largest sensing distance of a camera [m]: no floor camera reads a marker, and no depth
#: camera fits a wall line, beyond 50 m; the detection area is clipped against the plan and
#: the candidates in it are enumerated per step, so 1e6 m took minutes and 1e308 m broke the
#: geometry (SVD did not converge).
_RANGE_HI = 50.0
#: Largest offset of a sensor from the rear-axle midpoint [m]: a sensor on the platform.
_MOUNT_HI = 5.0


def _f(default, doc: str, source: str, *, lo=None, hi=None, lo_open=False, choices=None):
    return field(
        default=default,
        metadata={"doc": doc, "source": source, "lo": lo, "hi": hi, "lo_open": lo_open,
                  "choices": choices},
    )


class _Section:
    """Mixin: validate every field from its metadata after construction."""

    SECTION = ""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            md = f.metadata
            where = f"[{self.SECTION}] {f.name}"
            if md.get("choices") is not None:
                if value not in md["choices"]:
                    raise InputError(f"{where} must be one of {list(md['choices'])}, got {value!r}")
                continue
            if isinstance(f.default, bool):
                if not isinstance(value, bool):
                    raise InputError(f"{where} must be true or false, got {value!r}")
                continue
            if isinstance(f.default, (int, float)) and not isinstance(f.default, bool):
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise InputError(f"{where} must be a number, got {value!r}")
                if isinstance(f.default, int) and not isinstance(value, int):
                    raise InputError(f"{where} must be an integer, got {value!r}")
                if not math.isfinite(value):
                    raise InputError(f"{where} must be finite, got {value!r}")
                lo, hi = md.get("lo"), md.get("hi")
                if lo is not None and (value <= lo if md.get("lo_open") else value < lo):
                    op = ">" if md.get("lo_open") else ">="
                    raise InputError(f"{where} must be {op} {lo}, got {value!r}")
                if hi is not None and value > hi:
                    raise InputError(f"{where} must be <= {hi}, got {value!r}")


@dataclass(frozen=True)
class RobotConfig(_Section):
    """Platform geometry and motion (the seed's eq. 1 and the encoder model)."""

    SECTION = "robot"
    ts_s: float = _f(0.1, "sampling period of encoders, cameras and the EKF [s]",
                     "chosen: 10 Hz, the Orbbec Astra's and a typical floor camera's frame rate "
                     "(Table II value lost)", lo=0.0, lo_open=True, hi=5.0)
    speed_mps: float = _f(0.6, "nominal forward speed along every trajectory [m/s]",
                          "chosen: comfortable walking speed of walker users (0.5-0.8 m/s)",
                          lo=0.0, lo_open=True, hi=5.0)
    wheel_diameter_right_m: float = _f(0.30, "right rear wheel diameter d_r [m]",
                                       "seed Table II (0.30 m; the 12er's 12-inch wheels); range "
                                       "0.01-5 m (a caster to a drum; beyond, the encoder "
                                       "Jacobian is singular)",
                                       lo=_WHEEL_LO, hi=_WHEEL_HI)
    wheel_diameter_left_m: float = _f(0.30, "left rear wheel diameter d_l [m]",
                                      "seed Table II (0.30 m); range 0.01-5 m, as the right "
                                      "wheel", lo=_WHEEL_LO, hi=_WHEEL_HI)
    interaxle_m: float = _f(0.56, "distance b between the rear wheels [m]",
                            "Trionic Walker 12er: 62 cm overall width minus one tyre width; "
                            "range 0.05-10 m (a toy robot to a vehicle; beyond, the heading "
                            "from the encoders is singular)", lo=_AXLE_LO, hi=_AXLE_HI)


@dataclass(frozen=True)
class NoiseConfig(_Section):
    """Process and encoder noise."""

    SECTION = "noise"
    sigma_a: float = _f(0.5, "std of the forward acceleration noise [m/s^2]",
                        "chosen: human-pushed walker, accelerations of a few tenths of g",
                        lo=_SIGMA_LO, hi=_SIGMA_HI)
    sigma_alpha: float = _f(0.5, "std of the angular acceleration noise [rad/s^2]",
                            "chosen, same reasoning as sigma_a", lo=_SIGMA_LO, hi=_SIGMA_HI)
    encoder_sigma_right_rad: float = _f(1e-4, "std of the right encoder angle increment [rad]",
                                        "seed Table II (0.1 mrad)", lo=_SIGMA_LO, hi=_SIGMA_HI)
    encoder_sigma_left_rad: float = _f(1e-4, "std of the left encoder angle increment [rad]",
                                       "seed Table II (0.1 mrad)", lo=_SIGMA_LO, hi=_SIGMA_HI)
    odometry: str = _f("seed", "odometry motion model: 'seed' (process noise on the "
                       "accelerations, encoders measure v and omega) or 'proportional' "
                       "(plus pose noise that grows with the distance and angle of each step, "
                       "Thrun's odometry motion model, alphas below)",
                       "docs/model.md, \"Odometry motion model\"; off by default (the seed's)",
                       choices=("seed", "proportional"))
    odometry_alpha1: float = _f(0.01, "rotation variance per squared rotation, odometry = "
                                "'proportional' [rad^2/rad^2]",
                                "chosen (Thrun et al., Probabilistic Robotics, Table 5.6)",
                                lo=0.0, hi=10.0)
    odometry_alpha2: float = _f(0.001, "rotation variance per squared translation [rad^2/m^2]",
                                "chosen: heading std 0.11 rad after 100 m straight at the "
                                "default speed and period", lo=0.0, hi=10.0)
    odometry_alpha3: float = _f(0.01, "translation variance per squared translation [m^2/m^2]",
                                "chosen: along-track std 0.25 m after 100 m at the default "
                                "speed and period (sqrt(alpha3 D v ts))", lo=0.0, hi=10.0)
    odometry_alpha4: float = _f(0.001, "translation variance per squared rotation [m^2/rad^2]",
                                "chosen (Thrun et al., Table 5.6)", lo=0.0, hi=10.0)


@dataclass(frozen=True)
class CameraConfig(_Section):
    """Floor camera: detection area (truncated cone, robot frame) and pose-measurement noise."""

    SECTION = "camera"
    near_m: float = _f(0.3, "near distance r of the detection area [m]",
                       "docs/model.md, Candidates (gives the paper's ~430 corridor candidates); "
                       "at most 50 m, as far_m", lo=0.0, hi=_RANGE_HI)
    far_m: float = _f(1.7, "far distance R of the detection area [m]",
                      "docs/model.md, Floor camera (with r and beta: a 0.8 m grid, as the seed's); "
                      "at most 50 m: no floor camera reads a marker farther away, and the "
                      "detection area's candidates are enumerated per step",
                      lo=0.0, lo_open=True, hi=_RANGE_HI)
    half_angle_deg: float = _f(30.0, "half-aperture beta of the detection area [deg]",
                               "docs/model.md, Floor camera", lo=0.0, lo_open=True, hi=89.0)
    mount_x_m: float = _f(0.0, "forward offset of the camera (detection-area apex) from the "
                          "rear-axle midpoint [m]", "chosen: apex at the reference point; range -5..5 m (on "
                          "the platform)", lo=-_MOUNT_HI, hi=_MOUNT_HI)
    sigma_x_m: float = _f(0.01, "std of the measured landmark x in the camera frame [m]",
                          "chosen: Aruco pose error ~1 cm at 1-2 m", lo=_SIGMA_LO, hi=_SIGMA_HI)
    sigma_y_m: float = _f(0.01, "std of the measured landmark y in the camera frame [m]",
                          "chosen: as sigma_x_m", lo=_SIGMA_LO, hi=_SIGMA_HI)
    sigma_theta_deg: float = _f(1.0, "std of the measured relative heading [deg]",
                                "chosen: Aruco marker orientation error ~1 deg",
                                lo=_SIGMA_LO, hi=_SIGMA_DEG_HI)


@dataclass(frozen=True)
class RgbdConfig(_Section):
    """Front RGB-D camera (Orbbec Astra) measuring walls: distance and relative angle."""

    SECTION = "rgbd"
    enabled: bool = _f(True, "use wall measurements in the EKF", "scenario choice")
    near_m: float = _f(0.6, "near distance of the depth detection area [m]",
                       "Orbbec Astra datasheet: depth range 0.6-8 m; at most 50 m, as far_m",
                       lo=0.0, hi=_RANGE_HI)
    far_m: float = _f(float(_CAL["rgbd"]["far_m"]),
                      "far distance up to which walls are measured [m]",
                      _CAL["rgbd"]["far_m_source"] + "; the Orbbec Astra's datasheet range is "
                      "0.6-8 m, but a wall line fit needs dense depth points; at most 50 m: no "
                      "depth camera fits a wall line farther away", lo=0.0, lo_open=True,
                      hi=_RANGE_HI)
    half_angle_deg: float = _f(30.0, "half horizontal field of view [deg]",
                               "Orbbec Astra datasheet: 60 deg horizontal FOV",
                               lo=0.0, lo_open=True, hi=89.0)
    mount_x_m: float = _f(0.0, "forward offset of the RGB-D camera from the rear-axle "
                          "midpoint [m]", "chosen: measured from the reference point, as the "
                          "seed's (x_r, y_r) are not given; range -5..5 m (on the platform)",
                          lo=-_MOUNT_HI, hi=_MOUNT_HI)
    sigma_rho_m: float = _f(0.02, "std of the measured wall distance [m]",
                            "chosen: Astra per-pixel depth noise is ~1-2 cm at 2 m and grows "
                            "with range; a line fit over hundreds of wall points brings the "
                            "fitted distance to ~2 cm", lo=_SIGMA_LO, hi=_SIGMA_HI)
    sigma_angle_deg: float = _f(2.0, "std of the measured wall angle [deg]",
                                "chosen: line fit on the depth profile",
                                lo=_SIGMA_LO, hi=_SIGMA_DEG_HI)
    min_wall_length_m: float = _f(0.5, "shortest visible wall length that yields a "
                                  "measurement [m]", "chosen: enough points for a line fit; at most "
                                  "100 m, the longest chord of a 50 m sensing range",
                                  lo=0.0, hi=2 * _RANGE_HI)


@dataclass(frozen=True)
class PlacementConfig(_Section):
    """The bound and the candidate grid."""

    SECTION = "placement"
    xi_m: float = _f(float(_CAL["placement"]["xi_m"]), "uncertainty bound xi on f(P) [m]",
                     _CAL["placement"]["xi_m_source"] + "; at most 100 m: a bound wider than a "
                     "building floor asks for nothing", lo=0.0, lo_open=True, hi=100.0)
    grid: str = _f("square", "candidate grid: square or hex",
                   "docs/model.md, Candidates",
                   choices=("square", "hex"))
    wall_margin_m: float = _f(0.2, "no candidate closer than this to a wall [m]",
                              "chosen: markers stay off skirting and furniture feet; at most 10 m "
                              "(a wider margin leaves no candidate in any room)", lo=0.0,
                              hi=10.0)


SECTIONS: dict[str, type] = {
    c.SECTION: c for c in (RobotConfig, NoiseConfig, CameraConfig, RgbdConfig, PlacementConfig)
}


def section_from_mapping(cls: type, mapping: Mapping[str, Any] | None):
    """Build section ``cls`` from a TOML table; unknown keys are errors naming the key."""
    mapping = dict(mapping or {})
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(mapping) - names)
    if unknown:
        raise InputError(
            f"[{cls.SECTION}] unknown key {unknown[0]!r}; allowed keys: {sorted(names)}"
        )
    for f in dataclasses.fields(cls):
        if f.name in mapping and isinstance(f.default, float) and isinstance(mapping[f.name], int) \
                and not isinstance(mapping[f.name], bool):
            mapping[f.name] = float(mapping[f.name])
    return cls(**mapping)


def value_range(metadata: Mapping[str, Any]) -> str:
    """The range a numeric key is checked against, as interval text (``"(0, 50]"``); empty
    for keys without bounds.

    >>> value_range({"lo": 0.0, "lo_open": True, "hi": 50.0})
    '(0, 50]'
    >>> value_range({"lo": 1, "hi": None})
    '[1, inf)'
    >>> value_range({"lo": 0.0, "lo_open": True, "hi": 1.0, "hi_open": True})
    '(0, 1)'
    """
    lo, hi = metadata.get("lo"), metadata.get("hi")
    if lo is None and hi is None:
        return ""
    left = "(" if lo is None or metadata.get("lo_open") else "["
    right = ")" if hi is None or metadata.get("hi_open") else "]"
    return (f"{left}{'-inf' if lo is None else f'{lo:g}'}, "
            f"{'inf' if hi is None else f'{hi:g}'}{right}")


def default_rows(sections: Mapping[str, type] | None = None) -> list[dict]:
    """One dict per key of every section: section, key, default, unit, doc, source, range.

    ``unit`` is taken from the bracketed unit at the end of the key's description (``[m]``),
    empty for unit-less keys; ``range`` is :func:`value_range` (empty for keys that are not
    numbers).
    """
    rows = []
    for name, cls in (sections or SECTIONS).items():
        for f in dataclasses.fields(cls):
            doc = f.metadata["doc"]
            m = re.search(r"\s*\[([^\]]+)\]\s*$", doc)
            rows.append({"section": name, "key": f.name, "default": f.default,
                         "unit": m.group(1) if m else "", "doc": doc[:m.start()] if m else doc,
                         "source": f.metadata["source"], "range": value_range(f.metadata)})
    return rows


def describe_defaults(sections: Mapping[str, type] | None = None) -> str:
    """A plain-text table of every section, key, default, unit, description and source.

    >>> print(describe_defaults().splitlines()[0])
    [robot]
    """
    lines, current = [], None
    for row in default_rows(sections):
        if row["section"] != current:
            current = row["section"]
            lines.append(f"[{current}]")
        unit = f" [{row['unit']}]" if row["unit"] else ""
        rng = f"; range: {row['range']}" if row["range"] else ""
        lines.append(f"  {row['key']} = {row['default']!r}{unit}  # {row['doc']}; "
                     f"source: {row['source']}{rng}")
    return "\n".join(lines)
