"""The package's API over the extension module: marker recordings in, solved arms out, as
numpy arrays (frames first, float64, SI units)."""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Dict, Iterable, List, Optional, Sequence, Union

import numpy as np

from . import _armcomfort
from ._errors import InputError, OptionError

PathLike = Union[str, "os.PathLike[str]"]

#: The command's defaults (the same constants ``armcomfort convert`` shows in its help).
DEFAULTS: Dict[str, Any] = dict(_armcomfort.DEFAULTS)

_OPTIONS_DOC = """
    Options (the same as ``armcomfort convert``'s, with the same defaults; ``None`` keeps the
    default):

    map : str
        Landmark map, e.g. ``"shoulder=RSHO,elbow=RELB,wrist=RWRA+RWRB,hand=RFIN"``; wins over
        ``preset``. Without either the preset is detected from the marker names.
    preset : str
        A built-in marker set the names must follow (``plug-in-gait``, ``isb-cast``,
        ``motive-conventional``, ``ue-adl``, ``ue-adl-protocol``, ``pyomeca-box-transfer``).
    side : {"right", "left"}
        The arm to solve (default ``"right"``). Not given, :func:`convert` solves both arms of
        a recording whose markers (or ``map``, with ``right.``/``left.`` keys) give both, into
        one output; its summary then lists each arm's under ``"arms"``.
    subject, strength, model : path
        Subject TOML, strength-profile TOML, model TOML or JSON.
    max_gap : float
        Longest gap filled by interpolation, s (default 0.1).
    max_fill : float
        Longest elbow or wrist gap filled from the recording's own motion around it, s
        (default 2; ``0`` leaves every longer gap to the objective, ``--max-fill``).
    cutoff : float
        Low-pass cutoff of the zero-lag Butterworth filter, Hz (default 6).
    filter : bool
        ``False`` leaves the markers unfiltered (``--no-filter``).
    up, forward : str
        The recording's up axis and the subject's forward direction (``"+Z"``, ``"-X"``, ...);
        found from the markers when not given.
    thorax, hand_orientation : bool
        ``False`` is ``--no-thorax`` / ``--no-hand-orientation``.
    units : {"m", "dm", "cm", "mm", "um", "in"}
        The unit the positions are in (default metres).
    objective : {"comfort", "min-torque", "min-norm", "manipulability", "learned"}
        What the null space optimises (default ``"comfort"``).
    track : {"all", "hand"}
        What drives the solver (default ``"all"``: every measured landmark).
    weights : str
        Tracking weights, e.g. ``"elbow=1,hand=2"``.
    alpha, damping : float; iterations : int
        Null-space gain, largest damping (m), Newton refinements per frame.
    static : path
        The subject's static calibration trial (C3D, TRC or MCAP, the same marker names):
        the neutral posture and the markers' places on the arm from it (``--static``).
"""

_SETUP_KEYS = (
    "map", "preset", "side", "subject", "strength", "model", "max_gap", "max_fill", "cutoff",
    "filter",
    "up", "forward", "thorax", "hand_orientation", "units", "objective", "track", "weights",
    "alpha", "damping", "iterations", "static",
)


def _options(values: Mapping[str, Any]) -> Dict[str, Any]:
    out = {}
    for k, v in values.items():
        if v is None:
            continue
        out[k] = os.fspath(v) if isinstance(v, os.PathLike) else v
    return out


@dataclass
class Markers:
    """A marker recording: ``times`` ``(n,)`` in s, ``names`` of the ``m`` markers,
    ``positions`` ``(n, m, 3)`` in metres with NaN where a marker is occluded, and the frame
    ``rate`` in Hz.

    Make one with :func:`read_markers`, :meth:`from_arrays`, :meth:`from_mapping` or
    :meth:`from_ezc3d`; index it by name for one marker's ``(n, 3)`` track.
    """

    times: np.ndarray
    names: List[str]
    positions: np.ndarray
    rate: float
    source: str = "markers"
    #: Exact capture times in ns (an MCAP input's stamps); ``None`` = from ``times``.
    time_ns: Optional[np.ndarray] = field(default=None, repr=False)
    #: Where each frame's results are stamped, ns (an MCAP input's log times).
    log_time_ns: Optional[np.ndarray] = field(default=None, repr=False)
    warnings: List[str] = field(default_factory=list, repr=False)

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return int(self.positions.shape[0])

    @property
    def n_markers(self) -> int:
        """Number of markers."""
        return int(self.positions.shape[1])

    def __getitem__(self, name: str) -> np.ndarray:
        """The ``(n, 3)`` track of the marker ``name`` (m, NaN where occluded)."""
        try:
            return self.positions[:, self.names.index(name), :]
        except ValueError:
            raise KeyError(f"no marker {name!r}; markers: {', '.join(self.names)}") from None

    def __repr__(self) -> str:
        return (
            f"Markers({self.source!r}: {self.n_frames} frames of {self.n_markers} markers "
            f"at {self.rate:g} Hz)"
        )

    @classmethod
    def from_arrays(
        cls,
        positions: Any,
        names: Sequence[str],
        times: Any = None,
        rate: Optional[float] = None,
        source: str = "markers",
    ) -> "Markers":
        """Markers from ``positions`` ``(n, m, 3)`` (NaN where occluded), their ``names``,
        and ``times`` ``(n,)`` in s or a ``rate`` in Hz (times then start at 0)."""
        p = _float_array(positions, "positions")
        names = [str(n) for n in names]
        if p.ndim != 3 or p.shape[2] != 3 or p.shape[1] != len(names):
            raise OptionError(
                f"positions: shape {p.shape}, expected (frames, {len(names)}, 3) for "
                f"{len(names)} names"
            )
        t = _times(times, rate, p.shape[0])
        return cls(t, names, p, _rate(t, rate), source)

    @classmethod
    def from_mapping(
        cls,
        tracks: Mapping[str, Any],
        times: Any = None,
        rate: Optional[float] = None,
        source: str = "markers",
    ) -> "Markers":
        """Markers from ``{name: (n, 3) array}`` and ``times`` or a ``rate``."""
        names = [str(k) for k in tracks]
        if not names:
            raise OptionError("markers: an empty mapping; give {name: (n, 3) array}")
        arrays = []
        for k in tracks:
            a = _float_array(tracks[k], f"markers[{k!r}]")
            if a.ndim != 2 or a.shape[1] != 3:
                raise OptionError(f"markers[{k!r}]: shape {a.shape}, expected (frames, 3)")
            arrays.append(a)
        n = {a.shape[0] for a in arrays}
        if len(n) != 1:
            raise OptionError(f"markers: the tracks have different lengths {sorted(n)}")
        p = np.stack(arrays, axis=1)
        t = _times(times, rate, p.shape[0])
        return cls(t, names, p, _rate(t, rate), source)

    @classmethod
    def from_ezc3d(cls, c3d: Any = None, *, points: Any = None, labels: Any = None,
                   rate: Optional[float] = None, units: str = "mm",
                   source: str = "ezc3d") -> "Markers":
        """Markers from an ``ezc3d.c3d`` object (labels, rate and POINT:UNITS read from it),
        or from ezc3d's ``points`` array ``(4, m, n)`` (or ``(3, m, n)``) with its ``labels``,
        ``rate`` and ``units``. Times start at 0, as armcomfort's own C3D reader has them."""
        if c3d is not None:
            points = c3d["data"]["points"]
            labels = c3d["parameters"]["POINT"]["LABELS"]["value"]
            rate = float(c3d["header"]["points"]["frame_rate"])
            try:
                units = c3d["parameters"]["POINT"]["UNITS"]["value"][0]
            except (KeyError, IndexError):
                units = "mm"
        if points is None or labels is None or rate is None:
            raise OptionError("from_ezc3d: give a c3d object, or points, labels and rate")
        p = _float_array(points, "points")
        if p.ndim != 3 or p.shape[0] not in (3, 4) or p.shape[1] != len(labels):
            raise OptionError(
                f"points: shape {p.shape}, expected ezc3d's (4, {len(labels)}, frames)"
            )
        scale = _METRES.get(str(units).strip().lower())
        if scale is None:
            raise OptionError(f"units={units!r}: not one of {', '.join(_METRES)}")
        xyz = np.ascontiguousarray(p[:3].transpose(2, 1, 0))
        if scale != 1.0:
            xyz = xyz * scale
        n = xyz.shape[0]
        t = np.arange(n, dtype=np.float64) / float(rate)
        return cls(t, [str(s) for s in labels], xyz, float(rate), source)

    def to_pandas(self) -> Any:
        """A DataFrame indexed by time (s) with columns (marker, axis) in metres."""
        import pandas as pd  # type: ignore[import-untyped,unused-ignore]

        cols = pd.MultiIndex.from_product([self.names, ["x", "y", "z"]],
                                          names=["marker", "axis"])
        return pd.DataFrame(self.positions.reshape(self.n_frames, -1), index=pd.Index(
            self.times, name="time_s"), columns=cols)


_METRES = {"m": 1.0, "mm": 0.001, "cm": 0.01, "dm": 0.1, "in": 0.0254}


def _float_array(x: Any, what: str) -> np.ndarray:
    try:
        a = np.asarray(x)
    except Exception as e:  # noqa: BLE001 - any conversion failure names the argument
        raise OptionError(f"{what}: not an array ({e})") from None
    if a.dtype.kind not in "fiu":
        raise OptionError(f"{what}: dtype {a.dtype}, expected numbers (float64)")
    return np.ascontiguousarray(a, dtype=np.float64)


def _times(times: Any, rate: Optional[float], n: int) -> np.ndarray:
    if times is not None:
        t = _float_array(times, "times")
        if t.shape != (n,):
            raise OptionError(f"times: shape {t.shape}, expected ({n},)")
        return t
    if rate is None:
        raise OptionError("give times (s) or a rate (Hz)")
    if not (isinstance(rate, (int, float)) and np.isfinite(rate) and rate > 0):
        raise OptionError(f"rate={rate!r}: must be a positive number of Hz")
    return np.arange(n, dtype=np.float64) / float(rate)


def _rate(t: np.ndarray, rate: Optional[float]) -> float:
    if rate is not None:
        return float(rate)
    d = np.diff(t)
    return float(1.0 / np.median(d)) if d.size and np.median(d) > 0 else float("nan")


def read_markers(path: PathLike, *, channel: Optional[str] = None,
                 strip_prefix: bool = False) -> Markers:
    """Reads a recording's markers: C3D, TRC, or an MCAP marker channel (armcomfort's
    protobuf or JSON ``MarkerFrame``, or ROS 2 ``mocap4r2_msgs/msg/Markers``).

    ``channel`` names the MCAP topic when there are several; ``strip_prefix`` drops a
    ``Subject:`` prefix from C3D/TRC labels. Raises :class:`armcomfort.FileNotFoundError`
    or :class:`armcomfort.InputError` with the message ``armcomfort import`` or ``convert``
    would print.
    """
    d = _armcomfort.read_markers(os.fspath(path), channel, strip_prefix)
    t = d["times"]
    return Markers(t, list(d["names"]), d["positions"], _rate(t, d["rate"]), d["source"],
                   d["time_ns"], d["log_time_ns"], list(d["warnings"]))


class Result:
    """A solved recording: every channel ``armcomfort convert`` writes, as arrays (frames
    first, float64, SI units).

    Attributes: ``times`` (n,) s; ``time_ns`` (n,) int64; ``joint_names`` (j); ``angles``,
    ``velocities``, ``accelerations`` (n, j) rad, rad/s, rad/s^2; ``torques`` and
    ``capacities`` (n, j) N m; ``comfort`` and ``discomfort`` (n, j) per joint; ``dcl_star``
    (n,); ``limiting_joint`` (n,) index into ``joint_names`` (-1 for none); ``flags`` (n,)
    uint32 (:data:`FLAGS`); ``landmark_names`` (shoulder, elbow, wrist, hand); ``landmarks``
    (n, 4, 3) solved, ``measured`` (n, 4, 3) m, NaN where not measured; ``marker_errors``
    (n, 4) m, NaN where not measured, and ``tracked`` (n, 4) (``None`` when loaded from a
    ros2-profile file, which has no marker errors); ``frame``, ``segments``, ``subject``,
    ``settings``, ``model``, ``side``, ``rate``, ``map``, ``task``, ``warnings`` as plain
    Python values.

    ``arms`` maps each arm of the recording to its Result, by side: ``{"right": ..., "left":
    ...}`` (right first) for a file :func:`load` read with both arms, where this Result is
    one of them; ``{side: self}`` for one arm. ``for side, arm in result.arms.items()`` so
    walks every arm either way.
    """

    times: np.ndarray
    time_ns: np.ndarray
    joint_names: List[str]
    angles: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    torques: np.ndarray
    capacities: np.ndarray
    comfort: np.ndarray
    discomfort: np.ndarray
    dcl_star: np.ndarray
    limiting_joint: np.ndarray
    flags: np.ndarray
    landmark_names: List[str]
    landmarks: np.ndarray
    measured: Optional[np.ndarray]
    marker_errors: Optional[np.ndarray]
    tracked: Optional[np.ndarray]
    frame: Dict[str, Any]
    segments: List[Dict[str, Any]]
    subject: Dict[str, Any]
    settings: Dict[str, Any]
    side: Optional[str]
    warnings: List[str]
    arms: Dict[str, "Result"]

    _ARRAYS = ("times", "time_ns", "angles", "velocities", "accelerations", "torques",
               "capacities", "comfort", "discomfort", "dcl_star", "limiting_joint", "flags",
               "landmarks", "measured", "marker_errors", "tracked")

    def __init__(self, d: Mapping[str, Any]):
        for k, v in d.items():
            setattr(self, k, v)
        side = getattr(self, "side", None)
        self.arms = {side: self} if isinstance(side, str) else {}

    @property
    def n_frames(self) -> int:
        """Number of solved frames."""
        return int(self.times.shape[0])

    def joint(self, name: str) -> int:
        """The column of joint ``name`` in the per-joint arrays."""
        try:
            return self.joint_names.index(name)
        except ValueError:
            raise KeyError(f"no joint {name!r}; joints: {', '.join(self.joint_names)}") from None

    @property
    def limiting_names(self) -> List[str]:
        """The limiting joint's name per frame ("" for none)."""
        return [self.joint_names[i] if i >= 0 else "" for i in self.limiting_joint.tolist()]

    def __repr__(self) -> str:
        arms = (f", {self.side} arm of {', '.join(self.arms)}" if len(self.arms) > 1 else "")
        return (f"Result({self.n_frames} frames, {len(self.joint_names)} joints, "
                f"peak dcl* {float(np.max(self.dcl_star)) if self.n_frames else float('nan'):.3f}"
                f"{arms})")

    def to_pandas(self) -> Any:
        """A DataFrame indexed by time (s): one column per (quantity, joint or landmark).
        Needs pandas."""
        import pandas as pd  # type: ignore[import-untyped,unused-ignore]

        cols: Dict[Any, Any] = {}
        for q in ("angles", "velocities", "accelerations", "torques", "capacities",
                  "comfort", "discomfort"):
            a = getattr(self, q)
            for j, name in enumerate(self.joint_names):
                cols[(q, name)] = a[:, j]
        cols[("dcl_star", "")] = self.dcl_star
        cols[("limiting_joint", "")] = self.limiting_names
        cols[("flags", "")] = self.flags
        for q in ("landmarks", "measured"):
            a = getattr(self, q)
            if a is None:
                continue
            for k, lm in enumerate(self.landmark_names):
                for i, axis in enumerate("xyz"):
                    cols[(q, f"{lm}_{axis}")] = a[:, k, i]
        if self.marker_errors is not None:
            for k, lm in enumerate(self.landmark_names):
                cols[("marker_errors", lm)] = self.marker_errors[:, k]
        df = pd.DataFrame(cols, index=pd.Index(self.times, name="time_s"))
        df.columns = pd.MultiIndex.from_tuples(df.columns, names=["quantity", "name"])
        return df


def _as_markers(markers: Any, times: Any, rate: Optional[float], labels: Any) -> Markers:
    if isinstance(markers, Markers):
        return markers
    if isinstance(markers, (str, os.PathLike)):
        return read_markers(markers)
    if isinstance(markers, Mapping) and not _is_ezc3d(markers):
        return Markers.from_mapping(markers, times=times, rate=rate)
    if _is_ezc3d(markers):
        return Markers.from_ezc3d(markers)
    a = np.asarray(markers) if labels is not None else None
    if a is not None and a.ndim == 3 and a.shape[0] in (3, 4) and a.shape[1] == len(labels):
        if rate is None:
            raise OptionError("ezc3d points: give the rate (Hz)")
        # The unit is the `units` option's (armcomfort convert --units).
        return Markers.from_ezc3d(points=a, labels=labels, rate=rate, units="m")
    if a is not None:
        return Markers.from_arrays(a, labels, times=times, rate=rate)
    raise OptionError(
        f"markers: a {type(markers).__name__}; give a Markers, a path, a {{name: (n, 3) array}} "
        "mapping with times or a rate, an ezc3d c3d object, or an array with labels"
    )


def _is_ezc3d(x: Any) -> bool:
    try:
        return "data" in x and "parameters" in x and "header" in x
    except TypeError:
        return False


def solve(
    markers: Any,
    *,
    times: Any = None,
    rate: Optional[float] = None,
    labels: Optional[Sequence[str]] = None,
    map: Optional[str] = None,
    preset: Optional[str] = None,
    side: str = DEFAULTS["side"],
    subject: Optional[PathLike] = None,
    strength: Optional[PathLike] = None,
    model: Optional[PathLike] = None,
    max_gap: float = DEFAULTS["max_gap"],
    max_fill: float = DEFAULTS["max_fill"],
    cutoff: float = DEFAULTS["cutoff"],
    filter: bool = True,
    up: Optional[str] = None,
    forward: Optional[str] = None,
    thorax: bool = True,
    hand_orientation: bool = True,
    units: str = DEFAULTS["units"],
    objective: str = DEFAULTS["objective"],
    track: str = DEFAULTS["track"],
    weights: Optional[str] = None,
    alpha: Optional[float] = None,
    damping: Optional[float] = None,
    iterations: Optional[int] = None,
    static: Optional[PathLike] = None,
) -> Result:
    """Solves a recording in memory, as ``armcomfort convert`` does (same first pass, set-up
    and solver), and returns a :class:`Result`; nothing is written.

    ``markers`` is a :class:`Markers`, a path (read by :func:`read_markers`), a
    ``{name: (n, 3) array}`` mapping with ``times`` (s) or a ``rate`` (Hz), an ``ezc3d.c3d``
    object, or ezc3d's ``(4, m, n)`` points array with its ``labels`` and ``rate`` (then give
    ``units="mm"`` for millimetres), or an ``(n, m, 3)`` array with ``labels``. The GIL is
    released while solving.

    The numbers are ``convert``'s to rounding, with one exception: on an MCAP of more than
    12,000 marker messages ``convert`` measures the segment lengths, rate and heading on a
    sample of the file's chunks, while ``solve`` measures them on every frame, so a long
    recording's set-up (and so its numbers) can differ slightly.
    """
    m = _as_markers(markers, times, rate, labels)
    opts = _options({k: v for k, v in locals().items() if k in _SETUP_KEYS})
    d = _armcomfort.solve(m.source, list(m.names), _float_array(m.times, "times"),
                          _float_array(m.positions, "positions"), _int64(m.time_ns),
                          _int64(m.log_time_ns), opts)
    return Result(d)


solve.__doc__ = (solve.__doc__ or "") + _OPTIONS_DOC


def _int64(a: Any) -> Optional[np.ndarray]:
    return None if a is None else np.ascontiguousarray(a, dtype=np.int64)


def convert(
    inputs: Union[PathLike, Iterable[PathLike]],
    output: PathLike,
    *,
    compression: Optional[str] = None,
    profile: Optional[str] = None,
    viz: bool = True,
    viz_rate: Optional[float] = None,
    force: bool = False,
    skip_corrupt_chunks: bool = False,
    channel: Optional[str] = None,
    **options: Any,
) -> Union[Dict[str, Any], List[Dict[str, Any]]]:
    """Converts recordings (MCAP, or C3D / TRC imported first) as ``armcomfort convert IN...
    -o OUT`` does and returns the summary's numbers (a dict; a list of dicts for several
    inputs, then ``output`` is a directory and each output takes its input's file name).

    Writing options: ``compression`` (``"lz4"`` default, ``"zstd1"``, ``"zstd"``,
    ``"none"``), ``profile`` (``"protobuf"`` default, ``"ros2"``), ``viz=False``
    (``--no-viz``), ``viz_rate`` (Hz), ``force`` (overwrite), ``skip_corrupt_chunks``,
    ``channel`` (the marker topic); the set-up options are :func:`solve`'s. The GIL is
    released while converting: threads convert files in parallel.
    """
    opts = dict(options)
    opts.update(compression=compression, profile=profile, viz=viz, viz_rate=viz_rate,
                force=force, skip_corrupt_chunks=skip_corrupt_chunks, channel=channel)
    opts = _options(opts)
    if isinstance(inputs, (str, os.PathLike)):
        return _armcomfort.convert_file(os.fspath(inputs), os.fspath(output), opts)
    inputs = [os.fspath(i) for i in inputs]
    if not os.path.isdir(output):
        raise OptionError(f"{os.fspath(output)}: with several inputs, output must be an "
                          "existing directory")
    return [
        _armcomfort.convert_file(i, os.path.join(output, os.path.basename(i)), opts)
        for i in inputs
    ]


def import_markers(input: PathLike, output: PathLike, *, strip_prefix: bool = False,
                   json: bool = False, compression: Optional[str] = None,
                   force: bool = False) -> Dict[str, Any]:
    """Imports a C3D or TRC recording into an MCAP marker channel, as ``armcomfort import``
    does (``compression`` default ``"zstd1"``); returns the summary's numbers."""
    return _armcomfort.import_markers(os.fspath(input), os.fspath(output), strip_prefix,
                                      json, compression, force)


_SIDES = ("right", "left")


def load(path: PathLike, side: Optional[str] = None) -> Result:
    """Reads a file ``armcomfort convert`` wrote (protobuf or ros2 profile) back into the
    :class:`Result` that :func:`solve` returns for the same recording.

    A file with both arms (a recording whose markers map both, converted without
    ``--side``): ``side="left"`` or ``"right"`` gives that arm's Result; without ``side``,
    the first arm's (the right), and every arm's is in ``.arms``::

        both = armcomfort.load("trial.armcomfort.mcap")
        both.arms["left"].angles          # the same as load(path, side="left").angles

    Each arm's Result holds exactly what a one-arm conversion of that side would give, its
    own metadata record included (``side``, ``joints``, ...). A one-arm file gives its arm;
    ``side``, when given, must be that arm's. A side the file does not hold raises
    :class:`armcomfort.InputError` naming the arms it holds; a side other than ``"right"``
    or ``"left"``, :class:`armcomfort.OptionError`.
    """
    if side is not None and side not in _SIDES:
        raise OptionError(f"side: {side!r}; give \"right\" or \"left\" (or None)")
    d = _armcomfort.load(os.fspath(path))
    results = [Result(a) for a in d.pop("arms", None) or [d]]
    if len(results) > 1:
        arms = {r.side: r for r in results if r.side is not None}
        for r in results:
            r.arms = arms
    first = results[0]
    if side is None or side in first.arms:
        return first if side is None else first.arms[side]
    name = os.path.basename(os.fspath(path))
    if len(results) > 1:
        held = f"it holds the {' and '.join(first.arms)} arms: give side=" + " or side=".join(
            repr(s) for s in first.arms)
    elif first.side is not None:
        held = (f"it holds only the {first.side} arm (a one-arm conversion): load it without "
                f"side, or convert the recording again with both arms or --side {side}")
    else:
        held = "it holds one arm and its metadata does not say which: load it without side"
    raise InputError(f"{name} has no {side} arm: {held}")


class StreamSolver:
    """Solves live marker frames one at a time (a ROS 2 node's callback, a mocap SDK's):
    the first ``calibration`` frames are held and measured as ``convert``'s first pass
    measures a file (segment lengths, rate, heading), then every frame goes straight to the
    solver. :meth:`push` returns the frames it finished (after the pipeline's fixed delay of
    the gap filler and the zero-lag filter), :meth:`flush` the rest at the end.

    Each returned frame is a dict: ``time`` (s), ``time_ns``, ``angles``, ``velocities``,
    ``accelerations``, ``torques``, ``capacities``, ``comfort``, ``discomfort`` (j,),
    ``dcl_star``, ``limiting_joint``, ``flags``, ``landmarks`` and ``measured`` (4, 3),
    ``marker_errors`` and ``tracked`` (4,). The set-up options are :func:`solve`'s.
    """

    def __init__(self, names: Sequence[str], *, calibration: int = 200, **options: Any):
        self.names = [str(n) for n in names]
        self._inner = _armcomfort.Stream(self.names, int(calibration), _options(options))
        self.result: Optional[Dict[str, Any]] = None

    @property
    def calibrated(self) -> bool:
        """Whether the calibration frames have been measured and solving has started."""
        return bool(self._inner.calibrated)

    def push(self, time: float, positions: Any, *,
             time_ns: Optional[int] = None) -> List[Dict[str, Any]]:
        """Pushes one frame: ``time`` in s and ``positions`` ``(m, 3)`` in the names' order
        (NaN where occluded); returns the frames finished so far (often none). ``time_ns``,
        when given, is the exact stamp in ns (a ROS 2 header's), used instead of ``time``."""
        self._inner.push(float(time), _float_array(positions, "positions"),
                         None if time_ns is None else int(time_ns))
        return [f for _, f in self._inner.take()]

    def flush(self) -> List[Dict[str, Any]]:
        """Ends the stream and returns the remaining frames; ``self.result`` then holds the
        set-up (joint names, segments, frame, subject, settings) as :class:`Result` has it."""
        frames, info = self._inner.flush()
        self.result = info
        return [f for _, f in frames]


#: The bits of :attr:`Result.flags` (armcomfort.Comfort.flags).
FLAGS: Dict[str, int] = {
    "beyond_capacity": 1, "near_singular": 2, "at_joint_limit": 4, "out_of_reach": 8,
    "held": 16, "filled": 32, "refitted": 64, "elbow_predicted": 128,
    "wrist_predicted": 256, "hand_predicted": 512, "outside_strength_data": 1024,
    "filled_from_recording": 2048,
}
