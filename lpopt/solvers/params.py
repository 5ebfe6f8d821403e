"""Typed solver parameters: one frozen dataclass per method, over the shared :class:`Limits`.

Every knob of every method is a field declared once, with its default, its range or its
choices and its help, in the field-metadata style of :mod:`lpopt.config` (``doc``, ``lo``,
``hi``, ``lo_open``, ``hi_open``, ``choices``; :func:`lpopt.config.value_range` writes the
range). A value is checked once, when the object is built: a bad one is an
:class:`~lpopt.errors.InputError` that names the key, the requirement and the value
(``options['lp_share']: must lie in (0, 1), got 5``). :meth:`Limits.from_options` builds
an object from an options dict and :meth:`Limits.from_cli` from ``KEY=VALUE`` items (the
command line's ``--option``); the CLI's help, the JSON ``options`` key and the sidecars are
written from the same declarations (:meth:`Limits.describe`, :meth:`Limits.options`).

>>> p = HighsParams.from_cli(["mip_rel_gap=0.05"], time_limit=10)
>>> p.mip_rel_gap, p.time_limit, p.options()
(0.05, 10.0, {'mip_rel_gap': 0.05})
>>> LagrangianParams(step_factor=3)
Traceback (most recent call last):
...
lpopt.errors.InputError: options['step_factor']: must lie in (0, 2], got 3

The methods' own parameters (:class:`HighsParams`, ...) are declared here, below the
machinery, so that one module lists every knob; each solver module reads its own class.
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Mapping

import numpy as np

from ..config import value_range
from ..errors import InputError

__all__ = ["Limits", "knob", "GreedyParams", "GreedyPruneParams", "SeedGreedyParams",
           "IlpParams", "HighsParams", "LpRoundParams", "LagrangianParams", "CertifiedParams",
           "LIMIT_KEYS"]

#: The limits that are arguments of their own (``solve(time_limit=..., seed=...)``,
#: ``--time-limit``, ``--seed``), never ``options`` keys.
LIMIT_KEYS = ("time_limit", "seed")


def knob(default, doc: str, *, kind: str, lo=None, hi=None, lo_open=False, hi_open=False,
         choices=None, none: bool = False, suffixes=None):
    """A parameter field: its default, one help text and what a value must be.

    ``kind`` is ``"int"``, ``"float"``, ``"bool"``, ``"choice"`` (one of ``choices``, bools
    and strings compared by type), ``"path"`` (a file name ending in one of ``suffixes``),
    ``"columns"`` (column indices), ``"seconds"`` (a positive time) or ``"seed"``; ``lo``,
    ``hi`` (open ends ``lo_open``, ``hi_open``) bound a number; ``none`` lets None pass.
    """
    return field(default=default, metadata={
        "doc": doc, "kind": kind, "lo": lo, "hi": hi, "lo_open": lo_open, "hi_open": hi_open,
        "choices": choices, "none": none, "suffixes": suffixes})


def _is_number(v) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(
        v, (bool, np.bool_))


def _choice_text(choices) -> str:
    items = [repr(c) for c in choices]
    return items[0] if len(items) == 1 else f"{', '.join(items[:-1])} or {items[-1]}"


def _in_range(v, md) -> bool:
    lo, hi = md["lo"], md["hi"]
    return ((lo is None or (v > lo if md["lo_open"] else v >= lo))
            and (hi is None or (v < hi if md["hi_open"] else v <= hi)))


def _checked(where: str, md: Mapping[str, Any], value):
    """``value`` of a field with metadata ``md``, checked and in its declared type."""
    kind = md["kind"]
    if value is None and md["none"]:
        return None
    if kind == "choice":
        for c in md["choices"]:
            same = isinstance(value, (bool, np.bool_)) if isinstance(c, bool) \
                else isinstance(value, str) and not isinstance(c, bool)
            if same and value == c:
                return c
        raise InputError(f"{where}: must be {_choice_text(md['choices'])}, got {value!r}")
    if kind == "bool":
        if not isinstance(value, (bool, np.bool_)):
            raise InputError(f"{where}: must be True or False, got {value!r}")
        return bool(value)
    if kind == "int":
        if not isinstance(value, (int, np.integer)) or isinstance(value, (bool, np.bool_)) \
                or not _in_range(value, md):
            hi = "" if md["hi"] is None else f" and <= {md['hi']}"
            raise InputError(f"{where}: must be an integer >= {md['lo']}{hi}, got {value!r}")
        return int(value)
    if kind == "float":
        if not _is_number(value) or not math.isfinite(value) or not _in_range(value, md):
            raise InputError(f"{where}: must lie in {value_range(md)}, got {value!r}")
        return float(value)
    if kind == "seconds":
        if not _is_number(value) or not math.isfinite(value) or value <= 0:
            raise InputError(f"{where}: must be a positive number of seconds or None, "
                             f"got {value!r}")
        return float(value)
    if kind == "seed":
        if isinstance(value, np.random.Generator):
            return value
        if not isinstance(value, (int, np.integer)) or isinstance(value, (bool, np.bool_)) \
                or value < 0:
            raise InputError(f"{where}: must be None, an integer >= 0 or a numpy Generator, "
                             f"got {value!r}")
        return int(value)
    if kind == "path":
        if not isinstance(value, (str, os.PathLike)) or \
                Path(value).suffix.lower() not in md["suffixes"]:
            raise InputError(f"{where}: must end in {' or '.join(md['suffixes'])}, "
                             f"got {value}")
        return str(value)
    if kind == "any":  # an option of a method registered without declarations
        return value
    if kind == "columns":
        try:
            cols = np.asarray(value, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            cols = np.array([np.nan])
        if isinstance(value, (str, bytes)) or not np.all(np.isfinite(cols)) \
                or np.any(cols != np.round(cols)) or np.any(cols < 0):
            raise InputError(f"{where}: must be a list of column indices, got {value!r:.80}")
        return tuple(int(c) for c in cols)
    raise AssertionError(f"unknown parameter kind {kind!r}")  # pragma: no cover


_INT = re.compile(r"[+-]?\d+")


def cli_value(text: str):
    """A ``KEY=VALUE`` value: an int, a float, True/False (``true``/``false``, any case),
    None (``none``), a list of ints (``1,5,9``) or else the string.

    >>> [cli_value(t) for t in ("3", "0.5", "False", "none", "1,5", "ipm")]
    [3, 0.5, False, None, [1, 5], 'ipm']
    """
    text = text.strip()
    if _INT.fullmatch(text):
        return int(text)
    low = text.lower()
    if low in ("true", "false"):
        return low == "true"
    if low == "none":
        return None
    if "," in text and all(_INT.fullmatch(t.strip()) for t in text.split(",")):
        return [int(t) for t in text.split(",")]
    try:
        return float(text)
    except ValueError:
        return text


@dataclass(frozen=True, kw_only=True)
class Limits:
    """What stops a method, shared by every method's parameters (their base class).

    ``time_limit`` and ``seed`` are taken by every method (a method that does not need them
    ignores them) and are arguments of their own (``--time-limit``, ``--seed``);
    ``mip_rel_gap`` and ``max_iterations`` are ``options`` keys of the methods that list
    them in :attr:`OPTION_LIMITS`, and must keep their default elsewhere.
    """

    time_limit: float | None = knob(
        None, "seconds the method may run (None: no limit); when it strikes the best "
        "placement so far is returned, status LIMIT_REACHED", kind="seconds", none=True)
    mip_rel_gap: float = knob(
        0.0, "stop once the certified relative gap (objective - bound) / objective is at most "
        "this (0: only on a proof of optimality)", kind="float", lo=0.0, hi=1.0,
        hi_open=True)
    max_iterations: int | None = knob(
        None, "iteration limit (lagrangian: subgradient iterations over all phases; None: "
        "the method's own, 20000 without a time limit and none with one)", kind="int",
        lo=1, none=True)
    seed: Any = knob(None, "seed of every random choice (an integer >= 0, a numpy Generator "
                     "or None); the same seed gives the same answer", kind="seed", none=True)

    #: Registry name of the method these parameters configure (``lpopt.solvers.METHODS``).
    METHOD: ClassVar[str] = ""
    #: The limits besides time_limit and seed that are options of this method.
    OPTION_LIMITS: ClassVar[tuple[str, ...]] = ()

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            where = f.name if f.name in LIMIT_KEYS else f"options['{f.name}']"
            value = getattr(self, f.name)
            if f.name in _LIMIT_NAMES and f.name not in LIMIT_KEYS \
                    and f.name not in self.OPTION_LIMITS and value != f.default:
                raise InputError(f"options: method {self.METHOD!r} has no option "
                                 f"{f.name!r} (its options: {self._keys_text()})")
            object.__setattr__(self, f.name, _checked(where, f.metadata, value))
        self._check()

    def _check(self) -> None:
        """Checks that involve several fields (a subclass's)."""

    # ------------------------------------------------------------- the declarations
    @classmethod
    def option_fields(cls) -> tuple[dataclasses.Field, ...]:
        """The fields that are ``options`` keys of the method, in declaration order (the
        method's own fields after the limits of :attr:`OPTION_LIMITS`)."""
        return tuple(f for f in dataclasses.fields(cls)
                     if f.name not in _LIMIT_NAMES or f.name in cls.OPTION_LIMITS)

    @classmethod
    def option_help(cls) -> dict[str, str]:
        """``{key: help}`` of every options key."""
        return {f.name: f.metadata["doc"] for f in cls.option_fields()}

    @classmethod
    def describe(cls) -> list[dict]:
        """One dict per options key: key, default (as ``--option`` writes it), range (the
        interval or the choices; empty when any value of the kind goes), doc."""
        rows = []
        for f in cls.option_fields():
            md = f.metadata
            if md["kind"] == "choice":
                rng = "{" + ", ".join(_cli_text(c) for c in md["choices"]) + "}"
            elif md["kind"] in ("int", "float"):
                rng = value_range(md)
            elif md["kind"] == "path":
                rng = "*" + " or *".join(md["suffixes"])
            elif md["kind"] == "bool":
                rng = "{true, false}"
            elif md["kind"] == "columns":
                rng = "column indices (1,5,9)"
            else:
                rng = ""
            if md["none"]:
                rng = f"{rng} or none" if rng else "none"
            rows.append({"key": f.name, "default": _cli_text(f.default), "range": rng,
                         "doc": md["doc"]})
        return rows

    @classmethod
    def _keys_text(cls) -> str:
        return ", ".join(sorted(f.name for f in cls.option_fields())) or "none"

    # ------------------------------------------------------------- the boundary
    @classmethod
    def from_options(cls, options: Mapping[str, Any] | None = None, **limits) -> "Limits":
        """The parameters from an ``options`` dict (its keys: :meth:`option_fields`) and the
        limits (``time_limit=``, ``seed=``, or any field) as keywords.

        Every key is checked against the declarations; :meth:`options` returns the keys
        given, as checked.
        """
        if options is None:
            options = {}
        if not isinstance(options, Mapping):
            raise InputError(f"options: must be a dict, got {type(options).__name__}")
        keys = {f.name for f in cls.option_fields()}
        for key in options:
            if key not in keys:
                hint = f"; give {key} as its own argument" if key in LIMIT_KEYS else ""
                raise InputError(f"options: method {cls.METHOD!r} has no option {key!r} "
                                 f"(its options: {cls._keys_text()}){hint}")
        clash = sorted(set(options) & set(limits))
        if clash:
            raise InputError(f"options: {clash[0]!r} is given twice (in options and as a "
                             f"keyword)")
        unknown = sorted(set(limits) - {f.name for f in dataclasses.fields(cls)})
        if unknown:
            raise InputError(f"method {cls.METHOD!r} has no parameter {unknown[0]!r} "
                             f"(its options: {cls._keys_text()})")
        out = cls(**options, **limits)
        given = {**dict(options), **{k: v for k, v in limits.items()
                                     if k not in LIMIT_KEYS}}
        object.__setattr__(out, "_given", {k: getattr(out, k) for k in given})
        return out

    @classmethod
    def _accepted(cls) -> set[str]:
        """The keys :meth:`from_options` takes (the options; a class may add older ones)."""
        return {f.name for f in cls.option_fields()}

    @classmethod
    def from_cli(cls, items, **limits) -> "Limits":
        """The parameters from ``--option KEY=VALUE`` items (:func:`cli_value` reads each
        VALUE), and the limits as keywords. Every error is one :class:`InputError` line that
        names the option and the method's keys."""
        keys = cls._keys_text()
        out = {}
        for item in items:
            key, sep, text = item.partition("=")
            key = key.strip()
            if not sep or not key:
                raise InputError(f"--option {item!r}: must be KEY=VALUE (method "
                                 f"{cls.METHOD!r} takes: {keys})")
            if key not in cls._accepted():
                hint = f"; use --{key.replace('_', '-')}" if key in LIMIT_KEYS else ""
                raise InputError(f"--option {item}: method {cls.METHOD!r} has no option "
                                 f"{key!r} (its options: {keys}){hint}")
            if key in out:
                raise InputError(f"--option {item}: {key!r} is given twice (method "
                                 f"{cls.METHOD!r} takes: {keys})")
            out[key] = cli_value(text)
        if not out:
            return cls.from_options(None, **limits)
        try:
            return cls.from_options(out, **limits)
        except InputError as exc:
            raise InputError(f"--option {' '.join(items)}: {exc} (method {cls.METHOD!r} "
                             f"takes: {keys})") from None

    def options(self) -> dict[str, Any]:
        """The options that were set, as checked: the keys given to :meth:`from_options`
        (or :meth:`from_cli`, :meth:`replace`) in their order; for an object built directly,
        every options key that differs from its default. What the JSON ``options`` key and
        the sidecars record."""
        if hasattr(self, "_given"):
            return dict(self._given)
        return {f.name: getattr(self, f.name) for f in self.option_fields()
                if getattr(self, f.name) != f.default}

    def replace(self, **changes) -> "Limits":
        """A copy with ``changes`` (checked), recording them beside the options set."""
        names = {f.name for f in dataclasses.fields(self)}
        for key in changes:
            if key not in names:
                raise InputError(f"options: method {self.METHOD!r} has no option {key!r} "
                                 f"(its options: {self._keys_text()})")
        out = dataclasses.replace(self, **changes)
        given = {**self.options(),
                 **{k: getattr(out, k) for k in changes if k not in LIMIT_KEYS}}
        object.__setattr__(out, "_given", given)
        return out


_LIMIT_NAMES = frozenset(f.name for f in dataclasses.fields(Limits))


def _cli_text(value) -> str:
    """A value as ``--option`` takes it."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "none"
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


# ====================================================================== the methods


@dataclass(frozen=True, kw_only=True)
class GreedyParams(Limits):
    """``greedy``: no options (deterministic, O(nnz log n); ignores the limits)."""

    METHOD: ClassVar[str] = "greedy"


@dataclass(frozen=True, kw_only=True)
class GreedyPruneParams(Limits):
    """``greedy-prune``: no options."""

    METHOD: ClassVar[str] = "greedy-prune"


@dataclass(frozen=True, kw_only=True)
class SeedGreedyParams(Limits):
    """``seed-greedy``: the seed's greedy on the raw clause matrix."""

    METHOD: ClassVar[str] = "seed-greedy"
    ties: str = knob("lowest", "equal scores go to the lowest column index ('lowest') or to "
                     "a random column order drawn from seed ('random')", kind="choice",
                     choices=("lowest", "random"))


@dataclass(frozen=True, kw_only=True)
class IlpParams(Limits):
    """``ilp``: the cvxpy model solved by HiGHS."""

    METHOD: ClassVar[str] = "ilp"
    OPTION_LIMITS: ClassVar[tuple[str, ...]] = ("mip_rel_gap",)
    verbose: bool = knob(False, "let cvxpy and HiGHS log to the console (stderr)",
                         kind="bool")


#: ``lp_algorithm='auto'`` and ``watchdog='auto'`` switch at this many nonzeros.
_HIGHS_AUTO_NNZ = "300k"


@dataclass(frozen=True, kw_only=True)
class HighsParams(Limits):
    """``highs``: the multicover MIP in highspy, alone (the certified pipeline around it is
    :class:`CertifiedParams`)."""

    METHOD: ClassVar[str] = "highs"
    OPTION_LIMITS: ClassVar[tuple[str, ...]] = ("mip_rel_gap",)
    write_model: str | None = knob(
        None, "path of an .mps or .lp file to export the model to before solving",
        kind="path", suffixes=(".mps", ".lp"), none=True)
    warm_start: Any = knob(
        True, "start HiGHS from the greedy placement (True or 'greedy') or not (False)",
        kind="choice", choices=(True, False, "greedy"))
    warm_columns: tuple[int, ...] | None = knob(
        None, "columns (0-based, of the problem solved) to start from, completed by the greedy "
        "rule where they leave a row short; used instead of the greedy warm start when that "
        "is cheaper (lpopt place --guarantee passes the previous round's placement)",
        kind="columns", none=True)
    lp_algorithm: str = knob(
        "auto", f"LP solver inside the MIP (HiGHS mip_lp_solver): 'auto' ('ipm' above "
        f"{_HIGHS_AUTO_NNZ} nonzeros, where dual simplex may not finish the root LP of the big "
        f"reduced matrices, HiGHS's own choice below), 'simplex', 'ipm' or 'choose'",
        kind="choice", choices=("auto", "simplex", "ipm", "choose"))
    watchdog: Any = knob(
        "auto", f"run HiGHS in a child process and stop it when it overruns time_limit "
        f"(HiGHS 1.16 can spend minutes past it in root cut separation on big matrices): "
        f"'auto' (above {_HIGHS_AUTO_NNZ} nonzeros, with a time limit), True or False",
        kind="choice", choices=("auto", True, False))

    #: The options that made ``highs`` the certified pipeline before it had a name.
    LEGACY: ClassVar[tuple[str, ...]] = ("certify_gap", "lagrangian_share",
                                         "lagrangian_iterations", "probe", "probe_block_mass",
                                         "probe_share")

    @classmethod
    def _accepted(cls) -> set[str]:
        return super()._accepted() | (set(cls.LEGACY) if cls is HighsParams else set())

    @classmethod
    def from_options(cls, options=None, **limits):
        """As :meth:`Limits.from_options`; ``warm_start='lagrangian'`` or an option of the
        certified pipeline (:attr:`LEGACY`) gives :class:`CertifiedParams` (method
        ``certified``, the same stages as before) with a DeprecationWarning."""
        if cls is HighsParams and isinstance(options, Mapping) and (
                any(k in options for k in cls.LEGACY)
                or _is_str(options.get("warm_start"), "lagrangian")):
            return CertifiedParams.from_highs_options(options, **limits)
        return super().from_options(options, **limits)


def _is_str(value, text: str) -> bool:
    return isinstance(value, str) and value == text


@dataclass(frozen=True, kw_only=True)
class LpRoundParams(Limits):
    """``lp-round``: the LP relaxation, rounded."""

    METHOD: ClassVar[str] = "lp-round"
    rounds: int = knob(96, "number of randomised roundings", kind="int", lo=0)
    lp_algorithm: str = knob(
        "simplex", "HiGHS LP algorithm: 'simplex', 'ipm' (interior point) or 'pdlp' "
        "(first-order; its bound is re-certified from the duals)", kind="choice",
        choices=("simplex", "ipm", "pdlp"))


@dataclass(frozen=True, kw_only=True)
class LagrangianParams(Limits):
    """``lagrangian``: the Lagrangian heuristic with a certified bound
    (:func:`lpopt.solvers.lagrangian.lagrangian` says what each knob does). None stands for
    a default that depends on the run (its time limit, its costs)."""

    METHOD: ClassVar[str] = "lagrangian"
    OPTION_LIMITS: ClassVar[tuple[str, ...]] = ("mip_rel_gap", "max_iterations")
    step_factor: float = knob(0.1, "initial Held-Karp step factor lambda", kind="float",
                              lo=0.0, lo_open=True, hi=2.0)
    heuristic_iterations: int = knob(
        100, "subgradient iterations of a heuristic phase, each followed by a greedy on "
        "Lagrangian costs", kind="int", lo=1)
    fix_fraction: float = knob(
        0.1, "column fixing: share of the residual greedy's picks fixed per round",
        kind="float", lo=0.0, lo_open=True, hi=1.0)
    refine_fraction: float = knob(
        0.3, "refinement: initial share of rows covered by the fixed part of the best "
        "placement", kind="float", lo=0.0, lo_open=True, hi=1.0, hi_open=True)
    core: Any = knob(
        "auto", "'auto' (a core when n_cols > 10 n_rows), True or False: work on a core of "
        "low reduced-cost columns, re-priced on the full problem", kind="choice",
        choices=("auto", True, False))
    core_per_row: int = knob(5, "core: columns kept per row beyond its need", kind="int",
                             lo=1)
    max_stall_restarts: int | None = knob(
        None, "stop after this many restarts in a row that found no better placement (None: "
        "3 without a time limit, unlimited with one)", kind="int", lo=0, none=True)
    weighting_ratio: float | None = knob(
        None, "steps of the row-weighting local search per subgradient iteration (None: when "
        "all costs are equal, where it is the main primal heuristic and runs on the whole "
        "problem, 1000 with a time limit and 100 without; else 10, on the core; 0 turns it "
        "off)", kind="float", lo=0.0, hi=1e6, none=True)
    local_search: bool = knob(
        True, "drop redundant columns and try add-one/drop-some swaps on every heuristic "
        "placement", kind="bool")
    lp_init: Any = knob(
        "auto", "start the multipliers from the LP dual solved by HiGHS: 'auto' (IPM without "
        "crossover when nnz <= 5e6 and no core is used; True is 'auto'), 'simplex', 'ipm', "
        "'pdlp' or False (start from min c_j/|col j|); the dual's L(u) is offered as a bound",
        kind="choice", choices=("auto", "simplex", "ipm", "pdlp", True, False))
    lp_share: float = knob(0.4, "with a time limit, the LP gets at most this share of it",
                           kind="float", lo=0.0, lo_open=True, hi=1.0, hi_open=True)
    layers: Any = knob(
        "auto", "multicover: first build a placement as layers, one set cover per unit of "
        "need (each a Lagrangian search of its own, the later ones started from the first "
        "one's multipliers), whose union covers every row its need: 'auto' (with a time "
        "limit, some row needing >= 2 and nnz >= 2e5), True or False", kind="choice",
        choices=("auto", True, False))
    layers_share: float = knob(0.75, "with a time limit, the layers get this share of it",
                               kind="float", lo=0.0, lo_open=True, hi=1.0, hi_open=True)


@dataclass(frozen=True, kw_only=True)
class CertifiedParams(HighsParams):
    """``certified``: the pipeline of :mod:`lpopt.solvers.certified` (Lagrangian stage,
    block-sum probe, HiGHS to a gap target, HiGHS to ``mip_rel_gap``), with every knob of
    the HiGHS stages (:class:`HighsParams`) and those of the stages around them."""

    METHOD: ClassVar[str] = "certified"
    lagrangian: bool = knob(
        True, "run the Lagrangian method first: its placement starts HiGHS (instead of "
        "warm_start, warm_columns) and its bound is reported beside HiGHS's; HiGHS does not "
        "run when that bound proves the placement", kind="bool")
    lagrangian_share: float = knob(
        0.2, "share of time_limit given to the Lagrangian stage", kind="float", lo=0.0,
        lo_open=True, hi=1.0, hi_open=True)
    lagrangian_iterations: int = knob(
        2000, "the Lagrangian stage's subgradient iterations without a time limit",
        kind="int", lo=1)
    probe: Any = knob(
        "auto", "when the Lagrangian placement is one cost unit above its bound (integer "
        "costs), try to prove it optimal by block-sum probing (lpopt.solvers.probe: LPs only, "
        "for the long banded matrices where branch and bound stalls) before HiGHS: 'auto' "
        f"(above {_HIGHS_AUTO_NNZ} nonzeros), True or False", kind="choice",
        choices=("auto", True, False))
    probe_block_mass: float = knob(
        9.0, "probe: LP mass per block of columns (9: about 70 m of the corridor)",
        kind="float", lo=0.0, lo_open=True, hi=math.inf, hi_open=True)
    probe_share: float = knob(
        0.6, "probe: share of the time left after the Lagrangian stage given to the probe "
        "(HiGHS gets the rest if it fails)", kind="float", lo=0.0, lo_open=True, hi=1.0,
        hi_open=True)
    certify_gap: float | None = knob(
        0.01, "first solve to this relative gap, in (mip_rel_gap, 1) (HiGHS then prunes "
        "every node that cannot beat the incumbent by more than it, so the gap is certified "
        "far sooner than optimality), then go on to mip_rel_gap in the time left, from that "
        "placement (None: one HiGHS stage, to mip_rel_gap)", kind="float", lo=0.0,
        lo_open=True, hi=1.0, hi_open=True, none=True)

    def _check(self) -> None:
        if self.certify_gap is not None and not self.certify_gap > self.mip_rel_gap:
            raise InputError(f"options['certify_gap']: must be a number in (mip_rel_gap, 1) = "
                             f"({self.mip_rel_gap:g}, 1), got {self.certify_gap!r}")

    @classmethod
    def from_highs_options(cls, options: Mapping[str, Any], **limits) -> "CertifiedParams":
        """The pipeline that ``highs`` ran with these (older) options: the Lagrangian stage
        when ``warm_start='lagrangian'``, the gap stage when ``certify_gap`` is given."""
        mapped = dict(options)
        warm = mapped.pop("warm_start", True)
        lagrangian = _is_str(warm, "lagrangian")
        mapped.update(lagrangian=lagrangian, certify_gap=mapped.get("certify_gap"))
        if not lagrangian:
            mapped["warm_start"] = warm
        what = ", ".join(f"{k}={v!r}" for k, v in options.items()
                         if k in HighsParams.LEGACY or k == "warm_start")
        warnings.warn(f"method 'highs' with {what} is deprecated: it runs method 'certified' "
                      f"(the same stages); select that method instead", DeprecationWarning,
                      stacklevel=4)
        out = super(HighsParams, cls).from_options(mapped, **limits)
        given = {k: (getattr(out, k) if k != "warm_start" or not lagrangian else warm)
                 for k in options}
        object.__setattr__(out, "_given", given)
        return out
