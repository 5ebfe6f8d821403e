"""Verification of a placement by simulation: the full EKF along every trajectory.

Unlike the clause model, which assumes a reset to P_reset at every possible start, the
verifier runs one EKF per trajectory from the known initial pose (P_0 = P_reset) with a
camera update from every placed landmark in view (inside the detection area, line of sight),
and reports the largest f(P) reached. ``[trajectories] start`` changes the first pose as in
the clause model (docs/model.md, "Where a path starts"): ``marker`` starts from a diffuse
pose and ``given`` from its P_0, both updated by the placed markers in view at step 0;
``chained`` runs one EKF along each walker's trips in order, P carried across the junctions. With missed detections (``miss_prob > 0``) a Monte
Carlo drops whole *encounters* — a maximal run of consecutive steps in which one landmark is
in view — independently with probability ``miss_prob``, which is the event the seed's zeta
counts (a landmark passed by and not detected).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from . import _kernels
from ._io import progress
from .checks import check_probability
from .errors import InputError
from .scenario import Environment, Scenario, build_environment, xi_along, zone_regions
from .sensors.ekf import (
    diffuse_posterior,
    diffuse_start_covariance,
    given_start_covariance,
    measurement_update,
    reset_covariances,
    trajectory_states,
)
from .sensors.linearise import concat_linearised, linearise
from .sensors.models import camera_rows
from .sensors.visibility import visibility_along

__all__ = ["TrajectoryCheck", "VerifyResult", "verify_placement", "landmark_encounters",
           "scenario_mismatch", "Trace", "trace_trajectory", "no_clause_reason"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class TrajectoryCheck:
    """Outcome on one trajectory.

    Attributes
    ----------
    max_uncertainty_m : float
        Largest f(P_k) along the trajectory with every detection made.
    n_landmarks_met : int
        Distinct placed landmarks seen along the trajectory (m_i of the seed's zeta).
    n_encounters : int
        Encounters (runs of consecutive steps with one landmark in view).
    violation_rate : float or None
        Fraction of Monte Carlo runs in which f(P) exceeded xi (None without Monte Carlo).
    first_violation : dict or None
        Where f(P) first exceeds xi with every detection made: ``step``, ``t_s``, ``x_m``,
        ``y_m``, ``theta_deg`` of the nominal pose and ``uncertainty_m`` = f(P) there; None
        when the trajectory stays within xi.
    """

    max_uncertainty_m: float
    n_landmarks_met: int
    n_encounters: int
    violation_rate: float | None = None
    first_violation: dict | None = None


@dataclass(frozen=True)
class VerifyResult:
    trajectories: tuple
    xi_m: float
    miss_prob: float
    runs: int
    seed: int | None
    runtime_s: float

    @property
    def max_uncertainty_m(self) -> float:
        return max((t.max_uncertainty_m for t in self.trajectories), default=0.0)

    @property
    def n_violating(self) -> int:
        """Trajectories whose f(P) exceeds xi (at some step, that step's bound: ``[[zones]]``)
        with every detection made."""
        return int(sum(t.first_violation is not None for t in self.trajectories))

    @property
    def violation_rate(self) -> float | None:
        """Mean over trajectories of the Monte Carlo violation rate (None without runs)."""
        rates = [t.violation_rate for t in self.trajectories if t.violation_rate is not None]
        return float(np.mean(rates)) if rates else None

    def violations(self) -> list[dict]:
        """One dict per trajectory above xi: ``trajectory`` index and its first violation."""
        return [{"trajectory": i, **t.first_violation}
                for i, t in enumerate(self.trajectories) if t.first_violation is not None]

    def summary(self) -> dict:
        """The JSON keys of ``lpopt verify --json``."""
        return {
            "n_trajectories": len(self.trajectories),
            "max_uncertainty_m": self.max_uncertainty_m,
            "n_violating": self.n_violating,
            "violation_rate": self.violation_rate,
            "xi_m": self.xi_m,
            "miss_prob": self.miss_prob,
            "runs": self.runs,
            "seed": self.seed,
            "runtime_s": round(self.runtime_s, 4),
        }


def landmark_encounters(vis: sp.csr_matrix):
    """Split a (K, L) visibility matrix into encounters.

    Returns
    -------
    steps, landmarks, encounter : (N,) int64
        One entry per (step, landmark) sighting in (landmark, step) order, and the encounter
        number it belongs to; an encounter is a maximal run of consecutive steps in which that landmark is seen.
    n_encounters : int
    """
    coo = vis.tocoo()
    order = np.lexsort((coo.row, coo.col))
    steps = coo.row[order].astype(np.int64)
    lms = coo.col[order].astype(np.int64)
    if steps.size == 0:
        return steps, lms, np.zeros(0, np.int64), 0
    new = np.ones(steps.size, bool)
    new[1:] = (lms[1:] != lms[:-1]) | (steps[1:] != steps[:-1] + 1)
    enc = np.cumsum(new) - 1
    return steps, lms, enc, int(enc[-1] + 1)


def _camera_rows_for(states, steps, landmarks_xy, camera):
    H = np.empty((steps.size * 3, 5))
    var = np.empty(steps.size * 3)
    for i, (k, lm) in enumerate(zip(steps, landmarks_xy)):
        h, v = camera_rows(states[k], np.array([lm[0], lm[1], 0.0]), camera)
        H[3 * i:3 * i + 3] = h
        var[3 * i:3 * i + 3] = v
    return H, var


def _trace(lin, P0, K, steps, H, var, keep_sighting):
    """f(P_k) for k = 0..K-1 with the camera rows of the kept sightings."""
    sel = np.flatnonzero(keep_sighting)
    order = sel[np.argsort(steps[sel], kind="stable")]
    counts = np.bincount(steps[order], minlength=K) * 3
    ptr = np.zeros(K + 1, np.int64)
    ptr[1:] = np.cumsum(counts)
    rows = (3 * order[:, None] + np.arange(3)).ravel()
    return _kernels.covariance_trace(
        np.ascontiguousarray(lin.F, np.float64), np.ascontiguousarray(lin.Q, np.float64),
        np.ascontiguousarray(lin.meas_ptr, np.int64),
        np.ascontiguousarray(lin.meas_h, np.float64).reshape(-1, 5),
        np.ascontiguousarray(lin.meas_var, np.float64), np.ascontiguousarray(P0),
        ptr, np.ascontiguousarray(H[rows]).reshape(-1, 5), np.ascontiguousarray(var[rows]),
    )


def verify_placement(scenario: Scenario, landmarks_xy, *, env: Environment | None = None, miss_prob: float = 0.0,
                     runs: int = 0, seed: int | np.random.Generator | None = 0,
                     show_progress: bool = True) -> VerifyResult:
    """Run the full EKF with the placed landmarks along every trajectory of ``scenario``.

    Parameters
    ----------
    scenario : lpopt.scenario.Scenario
    landmarks_xy : (L, 2) array_like
        Placed landmark positions [m].
    env : Environment, optional
        Prebuilt environment of ``scenario``.
    miss_prob : float in [0, 1]
        Probability that an encounter with a landmark is missed (Monte Carlo only).
    runs : int
        Monte Carlo runs per trajectory (0: no Monte Carlo).
    seed : int, Generator or None
        Seed of the Monte Carlo.

    Returns
    -------
    VerifyResult
    """
    lm = np.asarray(landmarks_xy, dtype=np.float64).reshape(-1, 2) \
        if np.size(landmarks_xy) else np.zeros((0, 2))
    if not np.all(np.isfinite(lm)):
        raise InputError("placement: landmark coordinates must be finite numbers")
    miss_prob = check_probability(miss_prob, "miss_prob")
    if not isinstance(runs, (int, np.integer)) or runs < 0:
        raise InputError(f"runs must be a non-negative integer, got {runs!r}")
    t0 = time.perf_counter()
    if env is None:
        env = build_environment(scenario)
    walls = np.asarray(env.plan.walls, dtype=np.float64)
    use_walls = bool(scenario.rgbd.enabled)
    rng = np.random.default_rng(seed)
    xi = float(scenario.placement.xi_m)
    zones = zone_regions(scenario, env.plan)
    checks = []
    trajs = list(env.trajectories)
    vis_all, offsets = visibility_along(trajs, lm, env.plan.walls, scenario.camera)
    bar = progress(total=len(trajs), desc="verify", unit="traj", enabled=show_progress)
    try:
        # one EKF per trajectory, or per walker's chain of trips with start = "chained"
        for lo, hi in scenario.trajectories.chains(len(trajs)):
            vis = [sp.csr_matrix(vis_all[offsets[i]:offsets[i + 1]], dtype=bool)
                   for i in range(lo, hi)]
            prop = _Propagation(scenario, trajs[lo:hi], lm, vis, walls if use_walls else None)
            f_all = prop.trace()
            # the clause generator's per-step bound
            xi_k = np.broadcast_to(np.asarray(xi_along(zones, xi, prop.states[:, :2]),
                                              dtype=float), (prop.K,))
            bad = np.zeros(hi - lo, np.int64)
            for _ in range(runs):
                hit = rng.random(prop.n_encounters) >= miss_prob
                over = prop.trace(hit[prop.encounter]) > xi_k
                bad += [bool(np.any(over[a:b])) for a, b in prop.trip_slices]
            for j, (a, b) in enumerate(prop.trip_slices):
                mine = prop.sighting_trip == j
                checks.append(TrajectoryCheck(
                    float(np.max(f_all[a:b])), int(np.unique(prop.landmarks[mine]).size),
                    int(prop.trip_encounters[j]), bad[j] / runs if runs > 0 else None,
                    _first_violation(f_all[a:b], xi_k[a:b], prop.states[a:b],
                                     trajs[lo + j].ts_s)))
            bar.update(hi - lo)
    finally:
        bar.close()
    return VerifyResult(tuple(checks), xi, float(miss_prob), int(runs),
                        seed if isinstance(seed, (int, type(None))) else None,
                        time.perf_counter() - t0)


class _Propagation:
    """The full EKF of one trajectory with the placed landmarks: set up once, traced often.

    ``traj`` may also be a sequence of trajectories (with ``vis`` one visibility matrix
    each): one walker's trips walked in order (``[trajectories] start = "chained"``), run as
    one chain whose step 0 is the first trip's and whose junctions carry P unchanged
    (:func:`lpopt.sensors.linearise.concat_linearised`). Encounters never span a junction.
    The first pose follows ``[trajectories] start``.
    """

    def __init__(self, scenario: Scenario, traj, lm: np.ndarray, vis, walls):
        trips = list(traj) if isinstance(traj, (list, tuple)) else [traj]
        vis_list = list(vis) if isinstance(vis, (list, tuple)) else [vis]
        if len(vis_list) != len(trips):
            raise ValueError(f"{len(trips)} trips but {len(vis_list)} visibility matrices")
        parts = [trajectory_states(t) for t in trips]
        self.trip_offsets = np.zeros(len(trips) + 1, np.int64)
        self.trip_offsets[1:] = np.cumsum([s.shape[0] for s in parts])
        self.trip_slices = list(zip(self.trip_offsets[:-1].tolist(),
                                    self.trip_offsets[1:].tolist()))
        self.states = parts[0] if len(parts) == 1 else np.concatenate(parts)
        self.K = self.states.shape[0]
        self.lin = concat_linearised([
            linearise(s, t.ts_s, scenario.robot, scenario.noise, walls=walls,
                      rgbd=scenario.rgbd if walls is not None else None)
            for s, t in zip(parts, trips)])
        self.P0 = reset_covariances(self.states[:1, 2], scenario.robot, scenario.noise,
                                    scenario.camera)[0]
        self.start = scenario.trajectories.start
        if self.start == "given":
            self.P0 = given_start_covariance(scenario.trajectories.start_sigma_m,
                                             scenario.trajectories.start_sigma_theta_deg,
                                             scenario.robot, scenario.noise)
        elif self.start == "marker":
            self.P0 = diffuse_start_covariance(scenario.robot, scenario.noise)
        steps, lms, enc, counts, trip = [], [], [], [], []
        n_enc = 0
        for j, v in enumerate(vis_list):
            s_j, l_j, e_j, n_j = landmark_encounters(v)
            steps.append(s_j + self.trip_offsets[j])
            lms.append(l_j)
            enc.append(e_j + n_enc)
            trip.append(np.full(s_j.size, j, np.int64))
            counts.append(n_j)
            n_enc += n_j
        if len(vis_list) == 1:
            self.steps, self.landmarks, self.encounter = steps[0], lms[0], enc[0]
        else:
            self.steps, self.landmarks, self.encounter = (
                np.concatenate(x).astype(np.int64) for x in (steps, lms, enc))
        self.sighting_trip = np.concatenate(trip)
        self.trip_encounters = np.array(counts, np.int64)
        self.n_encounters = int(n_enc)
        self.H, self.var = _camera_rows_for(self.states, self.steps, lm[self.landmarks],
                                            scenario.camera)

    def first_pose(self, keep: np.ndarray) -> np.ndarray:
        """P after step 0: ``known`` and ``chained`` P_reset (no camera update, as in the
        clause model); ``given`` P_0 and ``marker`` the diffuse pose updated by the kept
        sightings at step 0 (from the diffuse pose in information form; the diffuse
        stand-in, f = 1000 m, when there is none)."""
        if self.start not in ("given", "marker"):
            return self.P0
        sel = np.flatnonzero(keep & (self.steps == 0))
        rows = (3 * sel[:, None] + np.arange(3)).ravel()
        if self.start == "given":
            return measurement_update(self.P0, self.H[rows], self.var[rows])
        post = diffuse_posterior(self.P0[3:, 3:], self.H[rows], self.var[rows]) \
            if sel.size else None
        return self.P0 if post is None else post

    def trace(self, keep_sighting=None) -> np.ndarray:
        """f(P_k), k = 0..K-1, with the kept sightings (default: every one)."""
        keep = np.ones(self.steps.size, bool) if keep_sighting is None else keep_sighting
        return _trace(self.lin, self.first_pose(keep), self.K, self.steps, self.H, self.var,
                      keep)


def _first_violation(f_all: np.ndarray, xi, states: np.ndarray, ts_s: float):
    """The first step with f(P) above the bound ``xi`` (a number or one per step)."""
    xi = np.broadcast_to(np.asarray(xi, dtype=float), f_all.shape)
    over = np.flatnonzero(f_all > xi)
    if not over.size:
        return None
    k = int(over[0])
    return {"step": k, "t_s": k * float(ts_s), "x_m": float(states[k, 0]),
            "y_m": float(states[k, 1]), "theta_deg": float(np.degrees(states[k, 2])),
            "uncertainty_m": float(f_all[k]), "xi_m": float(xi[k])}


@dataclass(frozen=True)
class Trace:
    """f(P) along one trajectory with a placement (every detection made).

    Attributes
    ----------
    trajectory : int
        Index of the trajectory in the environment.
    t_s : (K,) float
        Time of each step [s].
    uncertainty_m : (K,) float
        f(P_k) [m].
    xy : (K, 2) float
        Nominal positions [m].
    detection_steps, detection_landmarks : (N,) int64
        Every (step, landmark row) sighting, in step order; the step's f(P) is after the
        camera update.
    xi_m : float
        The scenario's ``[placement] xi_m``.
    first_violation : dict or None
        As :attr:`TrajectoryCheck.first_violation`.
    xi_steps_m : (K,) float or None
        The bound at every step where ``[[zones]]`` make it vary along the trajectory; None
        when it is ``xi_m`` everywhere.
    """

    trajectory: int
    t_s: np.ndarray
    uncertainty_m: np.ndarray
    xy: np.ndarray
    detection_steps: np.ndarray
    detection_landmarks: np.ndarray
    xi_m: float
    first_violation: dict | None
    xi_steps_m: np.ndarray | None = None


def trace_trajectory(scenario: Scenario, landmarks_xy, trajectory: int, *,
                     env: Environment | None = None) -> Trace:
    """The full EKF of :func:`verify_placement` along one trajectory, step by step.

    Parameters
    ----------
    scenario : lpopt.scenario.Scenario
    landmarks_xy : (L, 2) array_like
        Placed landmark positions [m].
    trajectory : int
        Index into ``env.trajectories`` (0-based).
    env : Environment, optional

    Returns
    -------
    Trace
    """
    lm = np.asarray(landmarks_xy, dtype=np.float64).reshape(-1, 2) \
        if np.size(landmarks_xy) else np.zeros((0, 2))
    if not np.all(np.isfinite(lm)):
        raise InputError("placement: landmark coordinates must be finite numbers")
    if env is None:
        env = build_environment(scenario)
    n = len(env.trajectories)
    if isinstance(trajectory, bool) or not isinstance(trajectory, (int, np.integer)) \
            or not 0 <= trajectory < n:
        raise InputError(f"trajectory: must be an index 0..{n - 1} of {scenario.name}'s {n} "
                         f"trajectories, got {trajectory!r}")
    traj = env.trajectories[int(trajectory)]
    walls = np.asarray(env.plan.walls, dtype=np.float64)
    # the walker's chain up to this trip (start = "chained"), else the trajectory alone
    lo = next(a for a, b in scenario.trajectories.chains(n) if a <= int(trajectory) < b)
    trips = list(env.trajectories[lo:int(trajectory) + 1])
    vis_all, offsets = visibility_along(trips, lm, env.plan.walls, scenario.camera)
    vis = [sp.csr_matrix(vis_all[offsets[i]:offsets[i + 1]], dtype=bool)
           for i in range(len(trips))]
    prop = _Propagation(scenario, trips, lm, vis, walls if scenario.rgbd.enabled else None)
    a, b = prop.trip_slices[-1]
    f_all = prop.trace()[a:b]
    states = prop.states[a:b]
    K = b - a
    xi = float(scenario.placement.xi_m)
    xi_k = xi_along(zone_regions(scenario, env.plan), xi, states[:, :2])  # [[zones]]
    mine = prop.sighting_trip == len(trips) - 1
    steps, landmarks = prop.steps[mine] - a, prop.landmarks[mine]
    order = np.argsort(steps, kind="stable")
    return Trace(int(trajectory), np.arange(K) * float(traj.ts_s), f_all,
                 np.asarray(traj.xy, dtype=float), steps[order], landmarks[order], xi,
                 _first_violation(f_all, xi_k, states, traj.ts_s),
                 None if np.all(np.asarray(xi_k) == xi) else
                 np.broadcast_to(np.asarray(xi_k, dtype=float), (K,)).copy())


def no_clause_reason(scenario: Scenario, env: Environment | None = None) -> dict:
    """Why a scenario's coverage has no clause (and "0 landmarks" is the optimum).

    Runs the full EKF with no marker along every trajectory (:func:`verify_placement` with
    no landmark) and says how far the largest uncertainty stays from the bound, in words
    that fit ``[trajectories] start``.

    Parameters
    ----------
    scenario : lpopt.scenario.Scenario
        A scenario whose coverage (:func:`lpopt.coverage.build_coverage`) has 0 clauses.
    env : Environment, optional
        Its prebuilt environment.

    Returns
    -------
    dict
        ``max_uncertainty_m`` (float, largest f(P) over every path with no marker [m]),
        ``xi_m`` (float, ``[placement] xi_m`` [m]), ``start`` (str, ``[trajectories]
        start``) and ``message`` (str, one sentence for the user).
    """
    res = verify_placement(scenario, np.zeros((0, 2)), env=env, show_progress=False)
    cfg = scenario.trajectories
    f_max = float(res.max_uncertainty_m)
    xi = float(scenario.placement.xi_m)
    n = len(res.trajectories)
    paths = f"{n} path{'s' if n != 1 else ''}"
    zones = " (or its [[zones]] bound)" if scenario.zones else ""
    if res.n_violating:
        head = (f"{res.n_violating} of {paths} exceed xi{zones} without any marker "
                f"(max f(P) = {f_max:.4f} m against xi = {xi:.4f} m), yet the coverage has no "
                f"clause: it is stale or was made for another scenario; rebuild it "
                f"(lpopt coverage --no-cache)")
        return {"max_uncertainty_m": f_max, "xi_m": xi, "start": cfg.start, "message": head}
    if cfg.start == "chained":
        walkers = len(cfg.chains(n))
        head = (f"every walker's day of trips stays within xi{zones} from its first start "
                f"without a marker (max f(P) = {f_max:.4f} m against xi = {xi:.4f} m over "
                f"{paths} walked by {walkers} walker{'s' if walkers != 1 else ''})")
        tail = ("each walker's first trip starts at a known pose and its trips are chained "
                "([trajectories] start = 'chained'); fewer walkers (longer chains), more "
                "paths or a smaller xi_m would need markers")
    else:
        head = (f"every path stays within xi{zones} from its start (max f(P) = {f_max:.4f} m "
                f"against xi = {xi:.4f} m over {paths})")
        if cfg.start == "known":
            tail = ("paths start at a known pose ([trajectories] start = 'known'); set start "
                    "= 'chained' or 'given' if trips do not start at a known pose")
        elif cfg.start == "given":
            tail = (f"paths start at a pose known to {cfg.start_sigma_m:g} m and "
                    f"{cfg.start_sigma_theta_deg:g} deg ([trajectories] start = 'given', "
                    f"start_sigma_m, start_sigma_theta_deg); raise them, or set start = "
                    f"'chained', if trips start less well known")
        else:  # marker: every path's first pose needs a marker, so no path means no clause
            tail = ("[trajectories] start = 'marker' asks for a marker at every path's first "
                    "pose, so a coverage without clauses has no path; check [trajectories] "
                    "count")
    return {"max_uncertainty_m": f_max, "xi_m": xi, "start": cfg.start,
            "message": f"{head}; {tail}"}


# Sections of a scenario that must agree between the scenario a placement was made for and
# the one it is verified on: the building, the sensors and the bound. The trajectories may
# differ on purpose (verifying on paths the placement never saw).
_MUST_MATCH = ("floorplan", "robot", "noise", "camera", "rgbd", "placement")


def _comparable(section: str, values: dict) -> dict:
    out = dict(values)
    if section == "floorplan" and out.get("path"):
        out["path"] = Path(str(out["path"])).name  # the same file in another checkout
    return out


def scenario_mismatch(made_for: dict, scenario) -> str | None:
    """Why a placement made for scenario ``made_for`` should not be verified on ``scenario``.

    Parameters
    ----------
    made_for : dict
        The ``scenario`` entry of the placement's ``.meta.json`` sidecar
        (:meth:`lpopt.scenario.Scenario.to_dict`).
    scenario : lpopt.scenario.Scenario
        The scenario to verify on, sensors already chosen.

    Returns
    -------
    str or None
        None when the name, building, sensors and bound agree (trajectories may differ);
        otherwise one phrase naming the first key that differs and both values.

    Examples
    --------
    >>> from lpopt.scenario import load_scenario
    >>> s = load_scenario("corridor")
    >>> scenario_mismatch(s.to_dict(), s) is None
    True
    >>> scenario_mismatch(s.to_dict(), s.replace(rgbd={"enabled": False}))
    'sensor configuration differs: [rgbd] enabled is True in the placement, False here'
    """
    here = scenario.to_dict()
    if made_for.get("name") != here["name"]:
        return (f"it was made for scenario {made_for.get('name')!r}, not {here['name']!r}")
    if (made_for.get("zones") or []) != (here.get("zones") or []):
        return (f"bound differs: [[zones]] are {made_for.get('zones') or []!r} in the "
                f"placement, {here.get('zones') or []!r} here")
    for section in _MUST_MATCH:
        a = _comparable(section, made_for.get(section) or {})
        b = _comparable(section, here[section])
        for key in sorted(set(a) | set(b)):
            if a.get(key) != b.get(key):
                what = ("sensor configuration" if section in ("rgbd", "camera", "robot", "noise")
                        else "building" if section == "floorplan" else "bound")
                return (f"{what} differs: [{section}] {key} is {a.get(key)!r} in the "
                        f"placement, {b.get(key)!r} here")
    return None
