"""Floor plans from ROS ``map_server`` occupancy grids (PGM/PNG image + YAML metadata).

Pipeline of :func:`load_ros_map`, each step a documented option:

1. **Read** the YAML (``image``, ``resolution``, ``origin``, ``negate``, ``occupied_thresh``,
   ``free_thresh``, ``mode``) and the image as map_server does: every Netpbm file (PGM P2/P5,
   PPM P3/P6, PBM P1/P4; 16-bit with ``maxval`` > 255 scaled by ``255 / maxval``) is parsed
   here, other formats (PNG, ...) go through scikit-image. Colour is averaged to grey,
   ``(r + g + b) / 3`` (alpha averaged in too in ``trinary`` mode, like map_server);
   occupancy is ``p = (255 - grey) / 255`` (``grey / 255`` with ``negate: 1``) and a pixel is
   free when ``p < free_thresh``; in ``raw`` mode the grey value is the occupancy in percent
   (:func:`_threshold`). Unknown (grey) and occupied pixels are both not walkable.
2. **Clean**: a morphological opening of the free mask with a disc of diameter
   ``walker_width_m`` removes every free region narrower than the walker (the laser "spikes"
   that leak through doors and windows, and slivers along walls); the largest 4-connected
   free component is kept; obstacles smaller than ``min_obstacle_area_m2`` (single-pixel
   clutter) are filled in.
3. **Vectorise**: the boundary of the cleaned mask is traced at sub-pixel precision
   (``skimage.measure.find_contours``), simplified with Douglas-Peucker at
   ``simplify_tolerance_m`` and cut into straight walls; walls shorter than
   ``min_wall_length_m`` are left out of ``FloorPlan.walls`` (``free`` keeps them).
4. **Segment rooms**: every regional maximum of the distance transform seeds a marker
   watershed; neighbouring basins merge when the passage between them is wider than
   ``door_width_m`` and nearly as wide as the narrower basin (``merge_ratio``), so corridors
   and open areas stay whole while rooms behind doors stay separate; rooms smaller than
   ``min_room_area_m2`` join the neighbour with the widest passage (:func:`segment_rooms`).
"""

from __future__ import annotations

import logging
import math
import re
from pathlib import Path

import numpy as np
import shapely
import yaml
from scipy import ndimage
from shapely.geometry import MultiPolygon, Polygon

from .._io import atomic_open
from ..errors import InputError
from .floorplan import FloorPlan, Room, boundary_segments, dropped_log_level

__all__ = ["OccupancyGrid", "read_pnm", "read_pgm", "write_pgm", "read_ros_map", "write_ros_map",
           "clean_free_mask", "segment_rooms", "mask_to_polygon", "load_ros_map"]

log = logging.getLogger(__name__)


class OccupancyGrid:
    """A ROS map as arrays (no cleaning).

    Attributes
    ----------
    free : np.ndarray of bool, shape (H, W)
        Free pixels, row 0 at the *top* of the image (largest y).
    occupied : np.ndarray of bool, shape (H, W)
    resolution_m : float
        Pixel size [m].
    origin : tuple of float
        ``(x, y, yaw)`` of the lower-left pixel corner [m, m, rad].
    path : Path
        The YAML file.
    """

    def __init__(self, free, occupied, resolution_m, origin, path):
        self.free = free
        self.occupied = occupied
        self.resolution_m = float(resolution_m)
        self.origin = tuple(float(v) for v in origin)
        self.path = Path(path)

    @property
    def shape(self) -> tuple[int, int]:
        return self.free.shape

    def pixel_to_world(self, rc: np.ndarray) -> np.ndarray:
        """Map (row, col) pixel coordinates (centre of pixel = integer) to world x, y [m].

        Parameters
        ----------
        rc : np.ndarray, shape (N, 2)

        Returns
        -------
        np.ndarray, shape (N, 2)
        """
        rc = np.asarray(rc, dtype=float)
        h = self.free.shape[0]
        x = (rc[:, 1] + 0.5) * self.resolution_m
        y = (h - rc[:, 0] - 0.5) * self.resolution_m
        ox, oy, yaw = self.origin
        c, s = math.cos(yaw), math.sin(yaw)
        return np.column_stack([ox + c * x - s * y, oy + s * x + c * y])


_PNM_MAGIC = {b"P1": (1, False), b"P2": (1, False), b"P3": (3, False),
              b"P4": (1, True), b"P5": (1, True), b"P6": (3, True)}


def read_pnm(path: str | Path) -> np.ndarray:
    """Read a Netpbm image (PBM, PGM or PPM; ASCII P1-P3 or binary P4-P6) as map_server does.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    np.ndarray of float, shape (H, W, C)
        Channel values on the 0..255 scale (``value * 255 / maxval``, not rounded, so 16-bit
        images with ``maxval > 255`` keep their precision), row 0 at the top; ``C`` is 1 for
        PBM/PGM and 3 for PPM. PBM bits are 1 = black (0) and 0 = white (255).

    Raises
    ------
    InputError
        Missing, truncated or malformed file, naming the file and what is wrong.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise InputError(f"map image {str(path)!r} does not exist") from None
    except OSError as exc:
        raise InputError(f"map image {str(path)!r} cannot be read: {exc}") from None
    where = f"map image {str(path)!r}"
    magic = data[:2]
    if magic not in _PNM_MAGIC:
        raise InputError(f"{where} must be a PGM/PPM/PBM file starting with P1-P6 (or a PNG), "
                         f"got {magic!r}")
    channels, binary = _PNM_MAGIC[magic]
    bitmap = magic in (b"P1", b"P4")
    # header: magic, width, height[, maxval] separated by whitespace; '#' comments to end of line
    tokens, pos = [], 2
    pattern = re.compile(rb"\s*(?:#[^\n]*(?:\n|$)\s*)*")
    while len(tokens) < (2 if bitmap else 3):
        m = pattern.match(data, pos)
        pos = m.end()
        m2 = re.compile(rb"\d+").match(data, pos)
        if m2 is None:
            fields = "width, height" + ("" if bitmap else ", maxval")
            raise InputError(f"{where} has a malformed PGM header ({magic.decode()}; expected "
                             f"{fields}), got {data[pos:pos + 20]!r}")
        tokens.append(int(m2.group()))
        pos = m2.end()
    width, height = tokens[:2]
    maxval = 1 if bitmap else tokens[2]
    if width <= 0 or height <= 0 or not 0 < maxval < 65536:
        raise InputError(f"{where} has a malformed PGM header: width={width}, height={height}, "
                         f"maxval={maxval}")
    n = width * height * channels
    if binary:
        pos += 1  # exactly one whitespace byte before the raster
        if bitmap:
            row_bytes = (width + 7) // 8
            need = row_bytes * height
        else:
            dtype = np.dtype(np.uint8) if maxval < 256 else np.dtype(">u2")
            need = n * dtype.itemsize
        raster = data[pos:pos + need]
        if len(raster) < need:
            raise InputError(f"{where} is truncated: header says {width}x{height} pixels "
                             f"({need} bytes), got {len(raster)} bytes")
        if bitmap:
            bits = np.unpackbits(np.frombuffer(raster, dtype=np.uint8).reshape(height, row_bytes),
                                 axis=1)[:, :width]
            img = 1 - bits.astype(np.int64)
        else:
            img = np.frombuffer(raster, dtype=dtype).astype(np.int64)
    else:
        body = data[pos:]
        if bitmap:  # P1 digits need no separating whitespace
            body = b" ".join(re.findall(rb"[01]", re.sub(rb"#[^\n]*", b"", body)))
        try:
            vals = np.array(body.split(), dtype=np.int64)
        except ValueError:
            raise InputError(f"{where} has non-numeric ASCII pixel data") from None
        if vals.size < n:
            raise InputError(f"{where} is truncated: header says {n} values, got {vals.size}")
        img = vals[:n]
        if bitmap:
            img = 1 - img
    img = img.reshape(height, width, channels)
    if img.max(initial=0) > maxval:
        raise InputError(f"{where} has pixel values above maxval {maxval}")
    return img.astype(float) * (255.0 / maxval)


def read_pgm(path: str | Path) -> np.ndarray:
    """Read a Netpbm map image (P1-P6) as 8-bit grey: colour channels averaged, rounded.

    See :func:`read_pnm`; the thresholding of :func:`read_ros_map` uses the unrounded values.

    Returns
    -------
    np.ndarray of uint8, shape (H, W)
        Row 0 at the top.
    """
    return np.asarray(np.round(read_pnm(path).mean(axis=2)), dtype=np.uint8)


def write_pgm(path: str | Path, image: np.ndarray) -> None:
    """Write a ``uint8`` image (row 0 at the top) as binary PGM (P5), atomically."""

    img = np.asarray(image)
    if img.ndim != 2 or img.dtype != np.uint8:
        raise InputError(f"write_pgm: image must be a 2-D uint8 array, got {img.dtype} "
                         f"{img.shape}")
    with atomic_open(path, "wb") as fh:
        fh.write(f"P5\n{img.shape[1]} {img.shape[0]}\n255\n".encode("ascii"))
        fh.write(np.ascontiguousarray(img).tobytes())


def write_ros_map(yaml_path: str | Path, image: np.ndarray, *, resolution_m: float,
                  origin=(0.0, 0.0, 0.0), occupied_thresh: float = 0.65,
                  free_thresh: float = 0.196) -> Path:
    """Write a map_server map: ``<stem>.pgm`` next to ``yaml_path`` and the YAML itself.

    Parameters
    ----------
    yaml_path : str or Path
    image : np.ndarray of uint8, shape (H, W)
        Row 0 at the top; 254 free, 0 occupied, 205 unknown (``negate: 0``).
    resolution_m : float
        Pixel size [m].
    origin : (x, y, yaw)
        Lower-left pixel corner [m, m, rad].

    Returns
    -------
    Path
        The PGM path.
    """

    yaml_path = Path(yaml_path)
    pgm = yaml_path.with_suffix(".pgm")
    write_pgm(pgm, image)
    ox, oy, yaw = (float(v) for v in origin)
    with atomic_open(yaml_path, "w", encoding="utf-8") as fh:
        fh.write(f"image: {pgm.name}\nresolution: {float(resolution_m):.6f}\n"
                 f"origin: [{ox:.6f}, {oy:.6f}, {yaw:.6f}]\nnegate: 0\n"
                 f"occupied_thresh: {occupied_thresh}\nfree_thresh: {free_thresh}\n")
    return pgm


def _read_image(path: Path) -> np.ndarray:
    """Channels of a map image on the 0..255 scale, shape (H, W, C), C in {1, 3, 4}.

    Netpbm files (recognised by their magic number, whatever the suffix) go through
    :func:`read_pnm`, other formats (PNG, ...) through scikit-image. 16-bit images are scaled
    by ``255 / maxval`` (``255 / 65535`` for PNG) without rounding; grey+alpha becomes
    RGBA (grey in all three colour channels), as SDL_image hands it to map_server.
    """
    if not path.exists():
        raise InputError(f"map image {str(path)!r} does not exist")
    try:
        with open(path, "rb") as fh:
            head = fh.read(2)
    except OSError as exc:
        raise InputError(f"map image {str(path)!r} cannot be read: {exc}") from None
    if head in _PNM_MAGIC or path.suffix.lower() in (".pgm", ".ppm", ".pbm", ".pnm"):
        return read_pnm(path)
    try:
        # scikit-image takes about 0.6 s to import; only ROS maps need it
        from skimage import io

        img = io.imread(path)
    except Exception as exc:  # imageio raises many types for broken files
        raise InputError(f"map image {str(path)!r} cannot be decoded: {exc}") from None
    img = np.asarray(img)
    if img.dtype == bool:
        img = img.astype(float) * 255.0
    elif np.issubdtype(img.dtype, np.integer):
        img = img.astype(float) * (255.0 / float(np.iinfo(img.dtype).max))
    else:  # float images are on the 0..1 scale
        img = np.clip(img.astype(float), 0.0, 1.0) * 255.0
    if img.ndim == 2:
        img = img[..., None]
    if img.ndim != 3 or img.shape[2] not in (1, 2, 3, 4):
        raise InputError(f"map image {str(path)!r} must be grey, grey+alpha, RGB or RGBA, got "
                         f"shape {img.shape}")
    if img.shape[2] == 2:
        img = img[..., [0, 0, 0, 1]]
    return img


_MODES = ("trinary", "scale", "raw")


def _threshold(channels: np.ndarray, *, mode: str, negate: bool, occupied_thresh: float,
               free_thresh: float) -> tuple[np.ndarray, np.ndarray]:
    """Free and occupied masks of map_server's image conversion (ROS 1 ``image_loader.cpp``).

    The colour channels are averaged, ``(r + g + b) / 3`` (in trinary mode an alpha channel is
    averaged in too, as map_server does); ``negate`` flips the average, ``c -> 255 - c``.
    Trinary and scale: ``occ = (255 - c) / 255``, free when ``occ < free_thresh``, occupied
    when ``occ > occupied_thresh`` (scale mode's in-between probabilities and its unknown
    transparent pixels are neither free nor occupied here, so both modes give the same
    masks). Raw: ``c`` is the occupancy value itself (0 free .. 100 occupied, above 100
    unknown); free when ``c / 100 < free_thresh``, occupied when
    ``occupied_thresh < c / 100 <= 1``.
    """
    c = channels.shape[2]
    if c == 4 and mode != "trinary":
        avg = channels[..., :3].mean(axis=2)
    else:
        avg = channels.mean(axis=2)
    if negate:
        avg = 255.0 - avg
    if mode == "raw":
        occ = avg / 100.0
        return occ < free_thresh, (occ > occupied_thresh) & (occ <= 1.0)
    occ = (255.0 - avg) / 255.0
    return occ < free_thresh, occ > occupied_thresh


def read_ros_map(yaml_path: str | Path) -> OccupancyGrid:
    """Read and threshold a map_server map (no cleaning).

    Raises
    ------
    InputError
        Missing or malformed YAML, missing key, bad value, missing or corrupt image.
    """

    yaml_path = Path(yaml_path)
    where = f"map YAML {str(yaml_path)!r}"
    try:
        # libyaml's safe loader where installed: it refuses deep nesting at once, where
        # the pure-Python one takes seconds per thousand levels before a RecursionError
        meta = yaml.load(yaml_path.read_text(encoding="utf-8"),
                         Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))
    except FileNotFoundError:
        raise InputError(f"{where} does not exist") from None
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        msg = str(exc).replace("\n", " ")
        raise InputError(f"{where} cannot be parsed: {msg}") from None
    except RecursionError:
        raise InputError(f"{where} cannot be parsed: it nests too deeply (a map YAML is one "
                         f"mapping of image, resolution, origin)") from None
    if not isinstance(meta, dict):
        raise InputError(f"{where} must be a mapping with image, resolution, origin, got "
                         f"{type(meta).__name__}")
    for key in ("image", "resolution", "origin"):
        if key not in meta:
            raise InputError(f"{where} is missing the required key {key!r}")
    res = meta["resolution"]
    if isinstance(res, bool) or not isinstance(res, (int, float)) or not math.isfinite(res) \
            or res <= 0:
        raise InputError(f"{where}: resolution must be a number > 0 [m/pixel], got {res!r}")
    origin = meta["origin"]
    if not (isinstance(origin, (list, tuple)) and len(origin) == 3
            and all(isinstance(v, (int, float)) and math.isfinite(v) for v in origin)):
        raise InputError(f"{where}: origin must be [x, y, yaw] numbers, got {origin!r}")
    negate = meta.get("negate", 0)
    if negate not in (0, 1, True, False):
        raise InputError(f"{where}: negate must be 0 or 1, got {negate!r}")
    thr = {}
    for key, default in (("occupied_thresh", 0.65), ("free_thresh", 0.196)):
        v = meta.get(key, default)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 <= v <= 1:
            raise InputError(f"{where}: {key} must be a number in [0, 1], got {v!r}")
        thr[key] = float(v)
    if thr["free_thresh"] > thr["occupied_thresh"]:
        raise InputError(f"{where}: free_thresh must be <= occupied_thresh, got "
                         f"{thr['free_thresh']} > {thr['occupied_thresh']}")
    image = meta["image"]
    if not isinstance(image, str) or not image:
        raise InputError(f"{where}: image must be a file name, got {image!r}")
    img_path = Path(image)
    if not img_path.is_absolute():
        img_path = yaml_path.parent / img_path
    if not img_path.exists():
        raise InputError(f"{where} points to image {str(img_path)!r}, which does not exist")
    mode = meta.get("mode", "trinary")
    if mode not in _MODES:
        raise InputError(f"{where}: mode must be one of {list(_MODES)}, got {mode!r}")
    free, occupied = _threshold(_read_image(img_path), mode=mode, negate=bool(negate),
                                occupied_thresh=thr["occupied_thresh"],
                                free_thresh=thr["free_thresh"])
    return OccupancyGrid(free, occupied, float(res), origin, yaml_path)


def _disk(radius_px: int) -> np.ndarray:
    r = int(radius_px)
    yy, xx = np.mgrid[-r:r + 1, -r:r + 1]
    return (xx ** 2 + yy ** 2) <= r * r + r  # a little fuller than r^2: rounder small discs


def clean_free_mask(free: np.ndarray, resolution_m: float, *, walker_width_m: float = 0.6,
                    min_obstacle_area_m2: float = 0.1, where: str = "free mask") -> np.ndarray:
    """Remove laser spikes and clutter from a free mask; keep the main free component.

    The free components other than the largest (after the opening) are dropped: logged
    with their count and area, as a warning when the area is material (10 m^2 or 1 % of the
    opened free area, :func:`lpopt.geometry.floorplan.dropped_log_level`).

    Parameters
    ----------
    free : np.ndarray of bool, shape (H, W)
    resolution_m : float
        Pixel size [m].
    walker_width_m : float, optional
        Free regions narrower than this disc diameter are removed [m].
    min_obstacle_area_m2 : float, optional
        Obstacles (holes of the free space) smaller than this are filled [m^2].
    where : str, optional
        What the mask is, for the log message (e.g. the map file).

    Returns
    -------
    np.ndarray of bool, shape (H, W)
        May be all False when nothing wide enough is free.
    """

    radius_px = max(int(round(walker_width_m / 2 / resolution_m)), 0)
    mask = np.asarray(free, dtype=bool)
    if radius_px > 0:
        mask = ndimage.binary_opening(mask, structure=_disk(radius_px))
    labels, n = ndimage.label(mask)
    if n == 0:
        return mask
    sizes = np.bincount(labels.ravel())
    sizes[0] = 0
    keep = int(np.argmax(sizes))
    mask = labels == keep
    if n > 1:
        px = resolution_m ** 2
        dropped = (int(sizes.sum()) - int(sizes[keep])) * px
        log.log(dropped_log_level(dropped, float(sizes.sum()) * px),
                "%s: %d free components apart from the largest are dropped (%.1f m^2, %.1f%% "
                "of the free area after removing regions narrower than walker_width_m = %g m)",
                where, n - 1, dropped, 100 * dropped / (float(sizes.sum()) * px),
                walker_width_m)
    if min_obstacle_area_m2 > 0:
        holes, nh = ndimage.label(~mask)
        if nh:
            hs = np.bincount(holes.ravel())
            border = np.unique(np.concatenate([holes[0], holes[-1], holes[:, 0], holes[:, -1]]))
            small = hs * resolution_m ** 2 < min_obstacle_area_m2
            small[border] = False
            small[0] = False
            mask = mask | small[holes]
    return mask


def mask_to_polygon(mask: np.ndarray, grid: OccupancyGrid, *, simplify_tolerance_m: float = 0.1,
                    keep_largest: bool = True) -> Polygon | MultiPolygon:
    """Vectorise a boolean mask into a shapely polygon in world coordinates.

    Contours are traced at the 0.5 level between pixel centres, simplified with
    Douglas-Peucker (``simplify_tolerance_m``); the largest ring is the shell, every other ring a
    hole. ``keep_largest`` keeps only the largest part when simplification splits the polygon.
    """
    # scikit-image takes about 0.6 s to import; only ROS maps need it
    from skimage import measure

    padded = np.pad(np.asarray(mask, dtype=float), 1)
    contours = measure.find_contours(padded, 0.5)
    polys = []
    for c in contours:
        if len(c) < 4:
            continue
        xy = grid.pixel_to_world(c - 1.0)
        poly = Polygon(xy)
        if not poly.is_valid:
            poly = shapely.make_valid(poly)
        poly = poly.simplify(simplify_tolerance_m, preserve_topology=True) \
            if simplify_tolerance_m > 0 else poly
        if poly.area > 0:
            polys.append(poly)
    if not polys:
        return Polygon()
    polys.sort(key=lambda g: -g.area)
    # rings alternate shell / hole by nesting depth; count containment to decide
    result = Polygon()
    reps = [p.representative_point() for p in polys]
    for i, poly in enumerate(polys):
        depth = sum(1 for j in range(i) if polys[j].contains(reps[i]))
        result = result.union(poly) if depth % 2 == 0 else result.difference(poly)
    result = shapely.make_valid(result)
    if not isinstance(result, (Polygon, MultiPolygon)):
        parts = [g for g in getattr(result, "geoms", []) if isinstance(g, (Polygon, MultiPolygon))]
        result = shapely.union_all(parts) if parts else Polygon()
    if keep_largest and isinstance(result, MultiPolygon):
        result = max(result.geoms, key=lambda g: g.area)
    return result


def _pair_stats(labels: np.ndarray, dist: np.ndarray):
    """Adjacent label pairs with their saddle (widest clearance on the border) and border length."""
    n = int(labels.max())
    keys, vals = [], []
    for a, b, da, db in ((labels[:, :-1], labels[:, 1:], dist[:, :-1], dist[:, 1:]),
                         (labels[:-1, :], labels[1:, :], dist[:-1, :], dist[1:, :])):
        sel = (a != b) & (a > 0) & (b > 0)
        lo, hi = np.minimum(a[sel], b[sel]), np.maximum(a[sel], b[sel])
        keys.append(lo.astype(np.int64) * (n + 1) + hi)
        vals.append(np.minimum(da[sel], db[sel]))
    key, val = np.concatenate(keys), np.concatenate(vals)
    if len(key) == 0:
        return np.zeros((0, 2), dtype=int), np.zeros(0), np.zeros(0)
    uniq, inv, count = np.unique(key, return_inverse=True, return_counts=True)
    saddle = np.zeros(len(uniq))
    np.maximum.at(saddle, inv, val)
    pairs = np.column_stack([uniq // (n + 1), uniq % (n + 1)]).astype(int)
    return pairs, saddle, count.astype(float)


def _merge_round(labels, dist, res, *, door_width_m, merge_ratio, min_room_area_m2):
    n = int(labels.max())
    peak = np.zeros(n + 1)
    np.maximum.at(peak, labels.ravel(), dist.ravel())
    area = np.bincount(labels.ravel(), minlength=n + 1) * res ** 2
    pairs, saddle, border_px = _pair_stats(labels, dist)
    if len(pairs) == 0:
        return labels, False
    border_m = border_px * res
    small_peak = np.minimum(peak[pairs[:, 0]], peak[pairs[:, 1]])
    wide = 2 * saddle >= door_width_m
    # open connection: the passage (or the sum of passages around an obstacle) is nearly as
    # wide as the narrower basin
    score = np.maximum(saddle / small_peak, border_m / (2 * small_peak))
    merge = wide & (score >= merge_ratio)
    small = np.minimum(area[pairs[:, 0]], area[pairs[:, 1]]) < min_room_area_m2
    parent = np.arange(n + 1)

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    # each basin merges at most once per round, so every decision uses up-to-date peaks
    touched = np.zeros(n + 1, dtype=bool)

    def merge_pass(priority, allowed) -> bool:
        # merge allowed pairs, highest priority first, each basin at most once
        done = False
        for idx in np.argsort(-priority, kind="stable"):
            a, b = pairs[idx]
            if allowed[idx] and not touched[a] and not touched[b]:
                parent[max(a, b)] = min(a, b)
                touched[[a, b]] = True
                done = True
        return done

    # small rooms join the neighbour with the widest passage only when nothing else merges
    merged = merge_pass(score, merge) or merge_pass(saddle, small)
    if not merged:
        return labels, False
    roots = np.array([find(i) for i in range(n + 1)])
    return roots[labels], True


def segment_rooms(mask: np.ndarray, resolution_m: float, *, door_width_m: float = 1.0,
                  merge_ratio: float = 0.75, min_room_area_m2: float = 4.0) -> np.ndarray:
    """Label the rooms of a free mask: watershed on the distance transform, then merging.

    Parameters
    ----------
    mask : np.ndarray of bool, shape (H, W)
        Cleaned free mask.
    resolution_m : float
        Pixel size [m].
    door_width_m : float, optional
        A passage narrower than this always separates two rooms [m].
    merge_ratio : float, optional
        Two neighbouring basins merge when the passage between them is wider than
        ``door_width_m`` and open: the clearance at the widest point of their common border
        (the saddle) is at least ``merge_ratio`` times the smaller basin's peak clearance, or
        the border length is at least ``merge_ratio`` times that basin's width (twice its
        peak clearance; this catches the two passages around a pillar). A corridor and its
        junctions become one room, a room behind a door stays separate.
    min_room_area_m2 : float, optional
        Rooms smaller than this are merged into the neighbour with the widest passage [m^2].

    Returns
    -------
    np.ndarray of int, shape (H, W)
        0 outside the free space, rooms labelled 1..R in decreasing area.

    Notes
    -----
    Markers are the regional maxima of the (slightly smoothed) distance transform with
    dynamics above one pixel (``skimage.morphology.h_maxima``); each grows into a basin by a
    marker watershed on the negated distance. Merging runs in rounds on the basin adjacency
    graph: in each round the qualifying pairs are taken by decreasing score, each basin at most
    once, then the statistics are recomputed; small rooms are merged once nothing else merges.
    """
    # scikit-image takes about 0.6 s to import; only ROS maps need it
    from skimage.morphology import h_maxima
    from skimage.segmentation import watershed

    mask = np.asarray(mask, dtype=bool)
    dist = ndimage.distance_transform_edt(mask) * resolution_m
    smooth = ndimage.gaussian_filter(dist, 1.0) * mask
    markers, n = ndimage.label(h_maxima(smooth, resolution_m))
    if n == 0:
        return np.zeros(mask.shape, dtype=int)
    labels = watershed(-smooth, markers, mask=mask)
    for _ in range(100):  # merge rounds until nothing changes (a handful in practice)
        labels, merged = _merge_round(labels, dist, resolution_m, door_width_m=door_width_m,
                                      merge_ratio=merge_ratio, min_room_area_m2=min_room_area_m2)
        if not merged:
            break
    # relabel 1..R by decreasing area (ties by first pixel) for deterministic names
    ids = np.unique(labels[labels > 0])
    sizes = np.bincount(labels.ravel())
    first = ndimage.minimum(np.arange(labels.size).reshape(labels.shape), labels, ids)
    order = sorted(range(len(ids)), key=lambda i: (-sizes[ids[i]], first[i]))
    lut = np.zeros(int(labels.max()) + 1, dtype=int)
    for new, i in enumerate(order, start=1):
        lut[ids[i]] = new
    return lut[labels]


def load_ros_map(yaml_path: str | Path, *, name: str | None = None, walker_width_m: float = 0.6,
                 min_obstacle_area_m2: float = 0.1, simplify_tolerance_m: float = 0.1,
                 min_wall_length_m: float = 0.3, door_width_m: float = 1.0,
                 merge_ratio: float = 0.75, min_room_area_m2: float = 4.0) -> FloorPlan:
    """Load a ROS ``map_server`` map as a cleaned, vectorised, room-segmented floor plan.

    Parameters
    ----------
    yaml_path : str or Path
        The map's YAML file (its ``image`` resolves against the YAML's folder).
    name : str, optional
        Plan name, default the YAML stem.
    walker_width_m : float, optional
        Diameter of the opening disc; narrower free regions are removed [m].
    min_obstacle_area_m2 : float, optional
        Smaller obstacles are filled in [m^2].
    simplify_tolerance_m : float, optional
        Douglas-Peucker tolerance for the boundary [m].
    min_wall_length_m : float, optional
        Shorter boundary pieces are left out of ``walls`` [m].
    door_width_m : float, optional
        Passages narrower than this separate rooms [m].
    merge_ratio : float, optional
        Basin merging threshold of :func:`segment_rooms`.
    min_room_area_m2 : float, optional
        Smallest room [m^2].

    Returns
    -------
    FloorPlan
        ``meta`` holds the cleaning statistics (pixels, areas, number of raw components).

    Raises
    ------
    InputError
        Bad YAML or image (see :func:`read_ros_map`), bad option, or no free region wider than
        the walker.
    """
    for key, val, lo_open in (("walker_width_m", walker_width_m, False),
                              ("min_obstacle_area_m2", min_obstacle_area_m2, False),
                              ("simplify_tolerance_m", simplify_tolerance_m, False),
                              ("min_wall_length_m", min_wall_length_m, False),
                              ("door_width_m", door_width_m, True),
                              ("merge_ratio", merge_ratio, True),
                              ("min_room_area_m2", min_room_area_m2, False)):
        if isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(val) \
                or val < 0 or (lo_open and val == 0):
            raise InputError(f"load_ros_map: {key} must be a finite number "
                             f"{'> 0' if lo_open else '>= 0'}, got {val!r}")
    grid = read_ros_map(yaml_path)
    res = grid.resolution_m
    raw_free_px = int(grid.free.sum())
    mask = clean_free_mask(grid.free, res, walker_width_m=walker_width_m,
                           min_obstacle_area_m2=min_obstacle_area_m2,
                           where=f"ROS map {str(grid.path)!r}")
    if not mask.any():
        raise InputError(f"map {str(grid.path)!r} has no free region wider than the walker "
                         f"(walker_width_m={walker_width_m}); raw free pixels: {raw_free_px}")
    free = mask_to_polygon(mask, grid, simplify_tolerance_m=simplify_tolerance_m)
    if free.is_empty:
        raise InputError(f"map {str(grid.path)!r}: the cleaned free space vectorised to an "
                         f"empty polygon")
    walls = boundary_segments(free, min_length_m=min_wall_length_m)
    labels = segment_rooms(mask, res, door_width_m=door_width_m, merge_ratio=merge_ratio,
                           min_room_area_m2=min_room_area_m2)
    rooms = []
    for lab in range(1, int(labels.max()) + 1):
        poly = mask_to_polygon(labels == lab, grid, simplify_tolerance_m=simplify_tolerance_m,
                               keep_largest=False)
        poly = poly.intersection(free)
        if not isinstance(poly, (Polygon, MultiPolygon)):
            parts = [g for g in getattr(poly, "geoms", []) if isinstance(g, (Polygon, MultiPolygon))]
            poly = shapely.union_all(parts) if parts else Polygon()
        if poly.area > 0:
            rooms.append(Room(f"room_{len(rooms) + 1:02d}", poly))
    meta = {"kind": "ros_map", "path": str(grid.path), "resolution_m": res,
            "shape_px": list(grid.shape), "raw_free_px": raw_free_px,
            "clean_free_px": int(mask.sum()),
            "raw_free_area_m2": raw_free_px * res * res,
            "clean_free_area_m2": float(mask.sum()) * res * res}
    log.info("ROS map %s: %.1f m^2 free, %d walls, %d rooms", grid.path, free.area,
             len(walls), len(rooms))
    return FloorPlan(free=free, walls=walls, rooms=tuple(rooms),
                     name=name or grid.path.stem, meta=meta)
