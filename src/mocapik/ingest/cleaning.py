"""One trial's tracker records: repair, and resample onto one time base.

Pure functions on the arrays of :func:`mocapik.ingest.reader.read_records`. Steps, per bird:
rows with a blank or non-finite field are dropped (a dropout); rows are sorted by time and
duplicated time stamps dropped; a run of exactly repeated poses (a log polled faster than the
tracker updates) collapsed to its first and last sample; hemisphere flips (the position's sign
flips) are undone; poses go to ``L``; gaps up to ``max_gap_s`` are filled by a monotone spline
(positions) and slerp (orientations), longer ones set the trial aside; positions and quaternions
(sign-continuous, so angle wrapping at +-180 degrees does not matter) are resampled onto one
uniform time base and low-pass filtered with a zero-lag Butterworth filter.

Rows that come in frames (every sensor at the same times, as a C3D file's virtual birds or a
wide log's) and need none of the repairs are cleaned for all sensors at once, with the same
arithmetic.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from mocapik.ingest.kinds import KINDS
from mocapik.ingest.problems import Repair
from mocapik.ingest.reader import MAX_RAW_BYTES, read_records
from mocapik.ingest.records import RAW_COLUMNS, TrialError, euler_zyx_matrix
from mocapik.ingest.spec import DatasetSpec

__all__ = ["MAX_RAW_BYTES", "RAW_COLUMNS", "CleaningParams", "GapError", "TrialError",
           "TrialPoses", "clean_records", "euler_zyx_matrix", "read_records"]  # fmt: skip


class GapError(TrialError):
    """A sensor's gap is longer than ``ingest.max_gap_s`` fills; ``start_s, end_s`` bound it.

    ``edge``: "start" or "end" where the gap runs from the file's start or to its end (the
    sensor seen later or lost earlier than the others), "" inside the file.
    """

    def __init__(self, message: str, start_s: float, end_s: float, edge: str = "") -> None:
        super().__init__(message)
        self.start_s, self.end_s, self.edge = start_s, end_s, edge

FloatArray = NDArray[np.float64]

FLIP_MIN_JUMP_M = 0.2  # a jump this large between two samples is no human movement
# How a gap at a file's edge is said (GapError.edge -> the words after its times).
EDGE_WORDS = {"end": " to the end of the file", "start": " (the start of the file)"}


@dataclass(frozen=True)
class CleaningParams:
    """How raw records are repaired (the ``[ingest]`` table of the pipeline config).

    Attributes:
        max_gap_s: longest gap of one bird that is filled (monotone spline, slerp) [s].
        cutoff_hz: Butterworth low-pass cut-off [Hz] (0 turns filtering off).
        filter_order: order of the Butterworth filter (doubled by the forward-backward pass).
        min_samples: fewest samples a trial may have (the filter needs a few periods).
        onset_fraction: movement onset and offset where fingertip speed crosses this fraction
            of its peak (used when trials.csv has no onset_s, offset_s).
        max_target_miss_m: a trial whose fingertip ends farther than this from its listed
            target [m] is set aside (a wrong target, or one out of the subject's reach).
    """

    max_gap_s: float = 0.05
    cutoff_hz: float = 6.0
    filter_order: int = 2
    min_samples: int = 30
    onset_fraction: float = 0.05
    max_target_miss_m: float = 0.15

    @property
    def filter_edge_s(self) -> float:
        """How long [s] the low-pass's ends follow their own samples' noise.

        One period of the cut-off: its step response settles within about half of one.
        """
        return 1.0 / self.cutoff_hz if self.cutoff_hz > 0.0 else 0.0


@dataclass(frozen=True, eq=False)
class TrialPoses:
    """Bird poses of one trial on a uniform time base, in ``L``.

    Attributes:
        time_s: (T,) sample times [s].
        birds: bird numbers, order of the second axis below.
        pos_m: (T, B, 3) bird origins in ``L`` [m].
        rot_bird_to_L: (T, B, 3, 3) rotations from each bird's frame to ``L``.
        notes: repairs made (dropped rows, flips undone, gaps filled).
    """

    time_s: FloatArray
    birds: tuple[int, ...]
    pos_m: FloatArray
    rot_bird_to_L: FloatArray
    notes: list[str] = field(default_factory=list)

    def select(self, keep: NDArray[np.bool_]) -> TrialPoses:
        """The samples where ``keep`` (T,) is True."""
        return TrialPoses(self.time_s[keep], self.birds, self.pos_m[keep],
                          self.rot_bird_to_L[keep], self.notes)  # fmt: skip

    def first_sensors(self, n: int) -> TrialPoses:
        """The first ``n`` sensors: the birds, without the landmark tracks that follow them."""
        if n == len(self.birds):
            return self
        return TrialPoses(self.time_s, self.birds[:n], self.pos_m[:, :n],
                          self.rot_bird_to_L[:, :n], self.notes)  # fmt: skip


def _flipped(pos_tx: FloatArray) -> NDArray[np.bool_]:
    """(T - 1, ...): the position's sign flips between samples (``pos_tx`` (T, ..., 3))."""
    direct = np.linalg.norm(np.diff(pos_tx, axis=0), axis=-1)
    mirrored = np.linalg.norm(pos_tx[1:] + pos_tx[:-1], axis=-1)
    return np.asarray((direct > FLIP_MIN_JUMP_M) & (mirrored < 0.5 * direct))


def _flip_signs(pos_tx: FloatArray) -> tuple[FloatArray, int]:
    """+1/-1 per sample undoing hemisphere flips, and how many flips were found."""
    if len(pos_tx) < 2:
        return np.ones(len(pos_tx)), 0
    flip = _flipped(pos_tx)
    sign = np.concatenate([[1.0], np.cumprod(np.where(flip, -1.0, 1.0))])
    if np.sum(sign < 0) > len(sign) / 2:
        sign = -sign
    return sign, int(flip.sum())


def clean_records(
    rows: FloatArray, spec: DatasetSpec, params: CleaningParams, notes: list[str] | None = None,
    *, still: bool = False,
) -> TrialPoses:
    """Repair and resample one trial's rows (from :func:`read_records`).

    ``still``: a static trial, in which a sensor may repeat its pose because the subject holds
    still: neither a dead sensor nor repeats to collapse.

    Raises:
        TrialError: a bird is missing or constant, a gap is too long, or the trial too short.
    """
    notes = list(notes or [])
    rows = _tracks_unturned(rows, spec)
    frames = _common_clock(rows, spec.sensors)
    done = None if frames is None else _clean_frames(rows, frames, spec, params, notes, still)
    if done is not None:
        return done
    _check_time_restarts(rows, spec)  # row k of the file's rows is line k + 2
    back = np.flatnonzero(np.diff(rows[:, 0]) < 0.0)
    if back.size:
        notes.append(Repair(f"{back.size} row(s) earlier in time than the row before (first: "
                            f"line {int(back[0]) + 3}): sorted", sensor=0, kind="rows_sorted",
                            number=back.size))  # fmt: skip
    finite = np.all(np.isfinite(rows), axis=1)
    if (~finite).sum():
        notes.append(Repair(f"{int((~finite).sum())} row(s) with a blank or non-finite field "
                            "dropped", sensor=0, kind="rows_dropped",
                            number=int((~finite).sum())))  # fmt: skip
    rows = rows[finite]
    birds = spec.sensors
    fraction = np.flatnonzero(rows[:, 1] % 1 != 0)
    if fraction.size:
        raise TrialError(f"bird must be a bird number, got {float(rows[fraction[0], 1]):g} "
                         f"(first in line {int(fraction[0]) + 2} of the rows kept)")  # fmt: skip
    present = set(np.unique(rows[:, 1]).astype(int))
    unknown = sorted(present - set(birds))
    if unknown:
        shifted = present == {b - 1 for b in birds}
        raise TrialError(f"bird number(s) {', '.join(map(str, unknown))} in column bird are not in "
                         f"dataset.toml [birds]{' or [landmark_tracks]' if spec.tracks else ''} "
                         f"({', '.join(map(str, birds))})" + (
                             ": the file numbers its sensors from 0, one below dataset.toml's; "
                             "number them as dataset.toml does, or renumber [birds]"
                             if shifted else ""))  # fmt: skip
    quat_all = _in_L(rows[:, 5:9], spec)  # one composition for all birds
    per_bird = [_bird_samples(rows, b, quat_all, spec, notes, still) for b in birds]
    if not still:  # a static trial is any still stretch: its common span is enough
        _ends_seen(per_bird, birds, spec, params)
    time_s = _time_base(max(t[0] for t, _ in per_bird), min(t[-1] for t, _ in per_bird), spec,
                        params)  # fmt: skip
    poses = np.empty((len(time_s), len(birds), 7))
    for k, (b, (t, pose)) in enumerate(zip(birds, per_bird, strict=True)):
        poses[:, k] = _on_time_base(t, pose, time_s, b, spec, params, notes)
    return _filtered(time_s, poses, birds, spec, params, notes)


def _in_L(quat: FloatArray, spec: DatasetSpec) -> FloatArray:
    """Tracker quaternions (N, 4), (x, y, z, w), turned from the transmitter frame to ``L``."""
    return _turned(_quaternion(tuple(float(v) for v in np.ravel(spec.rot_tx_to_L))), quat)


def _time_base(t0: float, t1: float, spec: DatasetSpec, params: CleaningParams) -> FloatArray:
    """The uniform sample times [s] from ``t0`` within ``t1``, at the dataset's rate.

    Raises:
        TrialError: fewer than ``params.min_samples`` of them.
    """
    period = 1.0 / spec.sampling_hz
    n = int(np.floor((t1 - t0) / period + 1e-9)) + 1
    if n < params.min_samples:
        raise TrialError(f"{max(n, 0)} samples common to all birds; the filter needs at least "
                         f"{params.min_samples}")  # fmt: skip
    return np.asarray(t0 + period * np.arange(n))


def _resampled(t: FloatArray, values: FloatArray, time_s: FloatArray) -> FloatArray:
    """``values`` (T, ...) at times ``t`` linearly interpolated at ``time_s``, column by column."""
    flat = values.reshape(len(t), -1)
    out = np.empty((len(time_s), flat.shape[1]))
    for c in range(flat.shape[1]):
        out[:, c] = np.interp(time_s, t, flat[:, c])
    return out.reshape((len(time_s), *values.shape[1:]))


def _filtered(time_s: FloatArray, poses: FloatArray, birds: tuple[int, ...], spec: DatasetSpec,
              params: CleaningParams, notes: list[str]) -> TrialPoses:  # fmt: skip
    """Poses (n, B, 7) on the time base, low-pass filtered, as :class:`TrialPoses`."""
    # scipy's submodules here are slow to load: imported where used, so that what reads no raw
    # file (mocapik check --quick) starts without them.
    from scipy.spatial.transform import Rotation

    from mocapik.ingest.lowpass import filtfilt

    n = len(time_s)
    if params.cutoff_hz > 0.0:
        nyquist = 0.5 * spec.sampling_hz
        if params.cutoff_hz >= nyquist:
            raise TrialError(f"cut-off {params.cutoff_hz} Hz is not below the Nyquist frequency "
                             f"{nyquist} Hz")  # fmt: skip
        try:
            poses = filtfilt(_low_pass(params.filter_order, params.cutoff_hz / nyquist), poses)
        except ValueError as exc:
            raise TrialError(f"{exc} (an order-{params.filter_order} filter, ingest."
                             "filter_order): a lower order, or a longer trial") from None
    rot = Rotation.from_quat(poses[..., 3:].reshape(-1, 4)).as_matrix().reshape(n, len(birds), 3, 3)
    return TrialPoses(time_s, birds, np.ascontiguousarray(poses[..., :3]), rot, notes)


def _common_clock(rows: FloatArray, sensors: tuple[int, ...]) -> NDArray[np.int64] | None:
    """(T, B) row numbers, in sensor order, when the rows are frames; else None.

    Frames: the rows in groups of one finite row of every sensor, in the same order in every
    group, the times never going back and each sensor's strictly increasing. A C3D file's or
    a wide log's frames share one time; a tracker that polls its sensors in turn gives each
    its own. Otherwise the per-sensor repairs are needed.
    """
    b = len(sensors)
    if b == 0 or len(rows) % b or len(rows) < 2 * b or not np.all(np.isfinite(rows)):
        return None
    grid = np.arange(len(rows)).reshape(-1, b)
    first = rows[:b, 1]
    if sorted(first) != sorted(float(s) for s in sensors) or np.any(rows[grid, 1] != first):
        return None
    if np.any(np.diff(rows[:, 0]) < 0.0) or np.any(np.diff(rows[grid, 0], axis=0) <= 0.0):
        return None
    return grid[:, [int(np.flatnonzero(first == s)[0]) for s in sensors]]


def _clean_frames(rows: FloatArray, frames: NDArray[np.int64], spec: DatasetSpec,
                  params: CleaningParams, notes: list[str],
                  still: bool) -> TrialPoses | None:  # fmt: skip
    """:func:`clean_records` of rows in frames (:func:`_common_clock`), all sensors at once.

    None where a sensor needs a repair (a repeated pose, a flip, a gap to fill) or is dead:
    the per-sensor way then repairs it and says so, or says what is wrong.
    """
    birds = spec.sensors
    t = rows[frames, 0]  # (T, B): each sensor's clock
    pos_tx = rows[frames, 2:5]  # (T, B, 3)
    period = 1.0 / spec.sampling_hz
    repeated = np.all(np.diff(rows[frames, 2:9], axis=0) == 0.0, axis=2)
    dead = not still and np.any(np.ptp(pos_tx, axis=0).max(axis=1) == 0.0)
    if (dead or repeated.any() or _flipped(pos_tx).any()
            or np.diff(t, axis=0).max() > 1.5 * period):  # fmt: skip
        return None
    for k, b in enumerate(birds):
        _check_time_base(t[:, k], b, spec)
    quat = _continuous(_in_L(rows[frames.ravel(), 5:9], spec).reshape(len(t), len(birds), 4))
    pose = np.concatenate([pos_tx @ spec.rot_tx_to_L.T + spec.pos_tx_in_L_m, quat], axis=2)
    time_s = _time_base(float(t[0].max()), float(t[-1].min()), spec, params)
    on_base = np.stack([_resampled(t[:, k], pose[:, k], time_s)
                        for k in range(len(birds))], axis=1)  # fmt: skip
    return _filtered(time_s, on_base, birds, spec, params, notes)


@lru_cache(maxsize=16)
def _quaternion(matrix: tuple[float, ...]) -> FloatArray:
    """The quaternion (x, y, z, w) of a 3x3 rotation given by its 9 entries, row-major.

    Once per dataset rather than per trial: scipy's conversion costs as much as a trial's
    composition.
    """
    from scipy.spatial.transform import Rotation

    quat: FloatArray = Rotation.from_matrix(np.reshape(matrix, (3, 3))).as_quat()
    return quat  # shared: never written to


@lru_cache(maxsize=16)
def _low_pass(order: int, cutoff: float) -> FloatArray:
    """The Butterworth low-pass's second-order sections (``cutoff`` over Nyquist).

    Designed once per setting, not per trial: the design costs as much as the filtering.
    """
    from mocapik.ingest.lowpass import butterworth_sos

    return butterworth_sos(order, cutoff)  # shared: never written to


def _bird_samples(rows: FloatArray, b: int, quat_all: FloatArray, spec: DatasetSpec,
                  notes: list[str], still: bool = False,
                  ) -> tuple[FloatArray, FloatArray]:  # fmt: skip
    """One bird's samples, sorted, deduplicated, repeats collapsed, flips undone, in ``L``.

    Returns its times (n,) [s] and poses (n, 7): position [m] and sign-continuous quaternion.
    """
    mine = np.flatnonzero(rows[:, 1] == b)
    if not len(mine):
        raise TrialError(f"bird {b} ({spec.sensor_name(b)}) has no records in this trial")
    if len(mine) == 1:
        raise TrialError(f"bird {b} ({spec.sensor_name(b)}) has a single record in this trial "
                         f"(at t = {float(rows[mine[0], 0]):g} s): the file is cut short, or "
                         "the bird was out of range for the rest of it")  # fmt: skip
    order = np.argsort(rows[mine, 0], kind="stable")
    if np.any(order != np.arange(len(order))):
        moved = int(np.sum(order != np.arange(len(order))))
        notes.append(Repair(f"bird {b}: rows out of time order, sorted", sensor=b,
                            kind="rows_sorted", number=moved))  # fmt: skip
    mine = mine[order]
    dup = np.concatenate([[False], np.diff(rows[mine, 0]) <= 0.0])
    if dup.any():
        notes.append(Repair(f"bird {b}: {int(dup.sum())} duplicated time stamp(s) dropped",
                            sensor=b, kind="duplicates_dropped", number=int(dup.sum())))
    mine = mine[~dup]
    if len(mine) < 2:
        raise TrialError(f"bird {b} ({spec.sensor_name(b)}): every time stamp is "
                         f"{float(rows[mine[0], 0]):g}: the time column does not "
                         "advance")  # fmt: skip
    if not still and np.ptp(rows[mine, 2:5], axis=0).max() == 0.0:
        raise TrialError(f"bird {b} ({spec.sensor_name(b)}): position is constant over the trial "
                         "(a dead sensor)")  # fmt: skip
    # A pose repeated to the last digit is the tracker's sample polled again (or a still
    # sensor's): a run of them keeps its first and last poll, which bound the hold.
    same = np.all(np.diff(rows[mine, 2:9], axis=0) == 0.0, axis=1)
    middle = np.concatenate([[False], same[:-1] & same[1:], [False]])
    if middle.any() and not still:
        notes.append(Repair(f"bird {b}: {int(same.sum())} repeated sample(s) (the log polls "
                            "faster than the tracker updates, or the sensor is still): the "
                            "pose is held between the first and the last of each run; "
                            f"{int(middle.sum())} collapsed", sensor=b,
                            kind="repeats_collapsed", number=int(middle.sum())))  # fmt: skip
        mine = mine[~middle]
    _check_time_base(rows[mine, 0], b, spec)
    pos_tx = rows[mine, 2:5]
    sign, n_flips = _flip_signs(pos_tx)
    if n_flips:
        notes.append(Repair(f"bird {b}: {n_flips} hemisphere flip(s) undone", sensor=b,
                            kind="flips_undone", number=n_flips))  # fmt: skip
    pose = np.empty((len(mine), 7))
    pose[:, :3] = (pos_tx * sign[:, None]) @ spec.rot_tx_to_L.T + spec.pos_tx_in_L_m
    pose[:, 3:] = _continuous(quat_all[mine])
    return rows[mine, 0], pose


def _gap_error(b: int, start_s: float, end_s: float, spec: DatasetSpec, params: CleaningParams,
               edge: str = "") -> GapError:  # fmt: skip
    """Bird ``b`` has no records from ``start_s`` to ``end_s`` [s], longer than the cleaning fills.

    ``edge``: as :class:`GapError`'s.
    """
    where = EDGE_WORDS.get(edge, "")
    return GapError(f"bird {b} ({spec.sensor_name(b)}) has no records for "
                    f"{end_s - start_s:.3f} s from t = {start_s:.3f} s{where}"
                    f"{_seen_hint(b, spec)}, longer than the {params.max_gap_s:.3f} s "
                    "ingest.max_gap_s fills", start_s, end_s, edge)  # fmt: skip


def _seen_hint(b: int, spec: DatasetSpec) -> str:
    """`` (the hand cluster: ...)``: when a virtual bird has no pose, by its recording kind."""
    hint = KINDS[spec.kind].gap_hint if spec.kind in KINDS else ""
    pelvis = getattr(spec.markers, "pelvis", ())
    also = (f", or the pelvis: fewer than 3 of {', '.join(pelvis)}" if isinstance(pelvis, tuple)
            and pelvis else "")  # fmt: skip
    return (f" ({hint.format(segment=spec.birds[b], pelvis=also)})" if hint
            and b in spec.birds else "")  # fmt: skip


def _frozen_runs(rows: FloatArray, spec: DatasetSpec,
                 params: CleaningParams) -> list[tuple[float, int, float, float]]:  # fmt: skip
    """Each bird's runs of one pose repeated to the last digit, longer than a gap may last.

    ``rows``: a trial's records as read. A run counts where it lasts longer than
    ``params.max_gap_s`` and 1.5 samples. Returns (held [s], bird, start [s], speed [m/s] of
    the bird's origin over the :data:`FROZEN_SPEED_S` before the run), per run.
    """
    shortest = params.max_gap_s + 1.5 / spec.sampling_hz
    seen = rows[np.isin(rows[:, 1], list(spec.birds)) & np.all(np.isfinite(rows), axis=1)]
    seen = seen[np.lexsort((seen[:, 0], seen[:, 1]))]  # by bird, then time (stable)
    # Sample k equals k + 1 of the same bird: the runs of one pose, all birds at once.
    same = np.all(np.diff(seen[:, 1:9], axis=0) == 0.0, axis=1)
    edges = np.diff(np.concatenate([[0], same.astype(np.int64), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    held = seen[ends, 0] - seen[starts, 0]
    runs = []
    for k, h in zip(starts[held > shortest], held[held > shortest], strict=True):
        b = seen[k, 1]
        mine = seen[seen[:, 1] == b]
        at = int(np.searchsorted(mine[:, 0], seen[k, 0]))
        j = max(int(np.searchsorted(mine[:, 0], seen[k, 0] - FROZEN_SPEED_S)), 0)
        span = mine[at, 0] - mine[j, 0]
        speed = float(np.linalg.norm(mine[at, 2:5] - mine[j, 2:5]) / span) if span else 0.0
        runs.append((float(h), int(b), float(seen[k, 0]), speed))
    return sorted(runs, key=lambda r: (r[1], r[2]))


FROZEN_SPEED_S = 0.05  # how far back a frozen run's speed before it is measured [s]
FROZEN_MOVING_M_S = 0.1  # a sensor this fast cannot then hold one pose to the last digit


def _said(run: tuple[float, int, float, float], spec: DatasetSpec) -> str:
    held, b, t0, _ = run
    return f"bird {b} ({spec.sensor_name(b)}) repeats one pose for {held:.3f} s from t = {t0:.3f} s"


def frozen_sensor(rows: FloatArray, spec: DatasetSpec, params: CleaningParams) -> str:
    """A bird that repeats one pose for longer than a gap may last, in words ("" for none).

    ``rows``: a trial's records as read; the longest run counts (:func:`_frozen_runs`). The
    cleaning takes such a run for a pose held (the log polls faster than the tracker updates,
    or the segment is still); this names it where a trial is judged on where its fingertip
    ended.
    """
    runs = _frozen_runs(rows, spec, params)
    return _said(max(runs), spec) if runs else ""


def stopped_mid_motion(rows: FloatArray, spec: DatasetSpec, params: CleaningParams,
                       before_s: float) -> str:  # fmt: skip
    """A bird that stops updating while it moves, before ``before_s`` [s], in words ("" none).

    A run of one pose (:func:`_frozen_runs`) that starts while the bird's origin moves at
    :data:`FROZEN_MOVING_M_S` or faster is no pose held: a moving segment would have to stop
    dead, and a real sensor's noise would still change its last digits. Its records are stale,
    not measurements; the longest such run starting before ``before_s`` counts.
    """
    stale = [r for r in _frozen_runs(rows, spec, params)
             if r[3] >= FROZEN_MOVING_M_S and r[2] < before_s]  # fmt: skip
    if not stale:
        return ""
    run = max(stale)
    return (f"{_said(run, spec)}, where it had moved at {100 * run[3]:.0f} cm/s: a sensor that "
            "stopped updating mid-movement, so its records there are stale")


def _ends_seen(per_bird: list[tuple[FloatArray, FloatArray]], birds: tuple[int, ...],
               spec: DatasetSpec, params: CleaningParams) -> None:  # fmt: skip
    """Refuse a bird whose records start later, or end earlier, than the file's by a gap.

    The common time base would otherwise cut the trial short there without a word: a cluster
    hidden from some time to the end looked like a recording stopped mid-reach.

    Raises:
        GapError: the longest such stretch, longer than ``params.max_gap_s`` fills.
    """
    first = min(float(t[0]) for t, _ in per_bird)
    last = max(float(t[-1]) for t, _ in per_bird)
    limit = params.max_gap_s + 1.5 / spec.sampling_hz
    lead = [(float(t[0]) - first, k) for k, (t, _) in enumerate(per_bird)]
    trail = [(last - float(t[-1]), k) for k, (t, _) in enumerate(per_bird)]
    (lead_s, k_lead), (trail_s, k_trail) = max(lead), max(trail)
    if max(lead_s, trail_s) <= limit:
        return
    if trail_s >= lead_s:
        raise _gap_error(birds[k_trail], last - trail_s, last, spec, params, "end")
    raise _gap_error(birds[k_lead], first, first + lead_s, spec, params, "start")


def _on_time_base(t: FloatArray, pose: FloatArray, time_s: FloatArray, b: int,
                  spec: DatasetSpec, params: CleaningParams,
                  notes: list[str]) -> FloatArray:  # fmt: skip
    """One bird's poses (n, 7) at its times ``t`` resampled at ``time_s``, gaps filled."""
    period = 1.0 / spec.sampling_hz
    # Between the first and the last poll of a repeated pose the pose was held: no gap.
    gaps = np.where(np.all(np.diff(pose, axis=0) == 0.0, axis=1), 0.0, np.diff(t))
    longest = int(np.argmax(gaps))
    if gaps[longest] > params.max_gap_s + 1.5 * period:
        raise _gap_error(b, float(t[longest]), float(t[longest + 1]), spec, params)
    out = np.empty((len(time_s), 7))
    n_filled = int(np.sum(gaps > 1.5 * period))
    if n_filled:
        filled_s = float(np.sum(gaps[gaps > 1.5 * period]))
        notes.append(Repair(f"bird {b}: {n_filled} gap(s) filled (positions by a monotone "
                            "spline, orientations by slerp)", sensor=b, kind="gaps_filled",
                            number=n_filled, seconds=filled_s))  # fmt: skip
        from scipy.interpolate import PchipInterpolator
        from scipy.spatial.transform import Rotation, Slerp

        # PCHIP, not a cubic spline: it does not overshoot between knots a few
        # microseconds apart, as polled logs have them (a cubic spline swung 90 degrees).
        out[:, :3] = PchipInterpolator(t, pose[:, :3], axis=0)(time_s)
        # The time base's last sample may pass t[-1] by a rounding error (t0 + k period):
        # np.interp and PCHIP take it, Slerp refuses it.
        at = np.clip(time_s, t[0], t[-1])
        out[:, 3:] = _continuous(Slerp(t, Rotation.from_quat(pose[:, 3:]))(at).as_quat())
        return out
    # Regular records: only the sub-sample offset of this bird's clock remains, where
    # linear interpolation errs by a dt^2 / 8 (0.1 mm at 10 m/s^2, 100 Hz).
    return _resampled(t, pose, time_s)


def _check_time_restarts(rows: FloatArray, spec: DatasetSpec) -> None:
    """Two recordings in one file: a bird's time jumps back by more than a few samples."""
    for b in np.unique(rows[:, 1][np.isfinite(rows[:, 1])]):
        mine = np.flatnonzero((rows[:, 1] == b) & np.isfinite(rows[:, 0]))
        t = rows[mine, 0]
        step = np.diff(t)
        back = np.flatnonzero(step < -10.0 / spec.sampling_hz)
        if back.size:
            k = int(back[0])
            raise TrialError(f"bird {int(b)}: the time goes back from {t[k]:.4g} s to "
                             f"{t[k + 1]:.4g} s at line {int(mine[k + 1]) + 2}: two recordings "
                             "in one file?")  # fmt: skip


def _tracks_unturned(rows: FloatArray, spec: DatasetSpec) -> FloatArray:
    """Rows with each landmark track's orientation the identity (a track has none).

    Its samples then go through the same repairs as a bird's, and its pose's origin is the
    landmark's path (:func:`mocapik.ingest.landmarks.landmark_table_arrays`).
    """
    if not spec.tracks:
        return rows
    track = np.isin(rows[:, 1], list(spec.tracks)) & np.all(np.isfinite(rows[:, 2:5]), axis=1)
    if not track.any():
        return rows
    rows = rows.copy()
    rows[track, 5:9] = (0.0, 0.0, 0.0, 1.0)
    return rows


def _check_time_base(time: FloatArray, bird: int, spec: DatasetSpec) -> None:
    """A bird's time stamps that cannot be seconds at the declared rate.

    Both their mean step and their median step must be off the declared period (by more than
    3x) for that: polled logs come in bursts (the median far below, the mean right), and a
    sensor lost for most of a trial, an occluded cluster's virtual bird, leaves few records,
    far apart on average but a period apart where it was seen (the mean far above, the median
    right): its gaps, not the rate, are what the cleaning then names. In a marker or segment
    file (a per-subject kind) a sensor seen in fewer frames than that is said to be.
    """
    step = float((time[-1] - time[0]) / (len(time) - 1))
    period = 1.0 / spec.sampling_hz
    if period / 3.0 <= step <= 3.0 * period:
        return
    if len(time) > 2 and period / 3.0 <= float(np.median(np.diff(time))) <= 3.0 * period:
        return
    # A per-subject kind's time stamps are its files' frames, whose rate the reading checks.
    if spec.kind in KINDS and KINDS[spec.kind].per_subject and step > period:
        frames = round((time[-1] - time[0]) / period) + 1
        raise TrialError(f"bird {bird} ({spec.sensor_name(bird)}) is seen in only {len(time)} of "
                         f"the {frames} frames from t = {time[0]:.3f} s to {time[-1]:.3f} s"
                         f"{_seen_hint(bird, spec)}: too few to follow it")  # fmt: skip
    hint = "check [tracker].sampling_hz and the time column"
    if spec.table is not None:  # a tracker-table: its time unit is declared in [table]
        from mocapik.ingest.tracker_table import SECONDS_PER_TIME_UNIT

        raw = step / SECONDS_PER_TIME_UNIT[spec.table.time_unit]
        for unit, seconds in SECONDS_PER_TIME_UNIT.items():
            if unit != spec.table.time_unit and period / 3.0 <= raw * seconds <= 3.0 * period:
                hint = (f"the time column looks like {unit}, not {spec.table.time_unit}: set "
                        f"[table].time_unit = \"{unit}\"")  # fmt: skip
    else:
        for unit, factor in (("milliseconds", 1e3), ("microseconds", 1e6)):
            if period / 3.0 <= step / factor <= 3.0 * period:
                hint = f"the time column looks like {unit}, not seconds (time_s)"
    raise TrialError(f"bird {bird} ({spec.sensor_name(bird)}): its time stamps are {step:.6g} "
                     f"apart, but dataset.toml [tracker].sampling_hz = {spec.sampling_hz:g} means "
                     f"{period:.6g} s: {hint}")  # fmt: skip


def _turned(turn: FloatArray, quat: FloatArray) -> FloatArray:
    """The rotations ``turn * quat`` (N, 4), quaternions (x, y, z, w); ``quat`` normalised.

    Raises:
        TrialError: a row's quaternion is zero (no rotation).
    """
    norm = np.linalg.norm(quat, axis=1)
    if np.any(norm == 0.0):
        raise TrialError(f"row {int(np.argmin(norm)) + 1} of the rows kept has no orientation "
                         "(a zero quaternion)")  # fmt: skip
    x, y, z, w = (quat / norm[:, None]).T
    x0, y0, z0, w0 = turn
    return np.stack([w0 * x + x0 * w + y0 * z - z0 * y, w0 * y - x0 * z + y0 * w + z0 * x,
                     w0 * z + x0 * y - y0 * x + z0 * w, w0 * w - x0 * x - y0 * y - z0 * z],
                    axis=1)  # fmt: skip


def _continuous(quat: FloatArray) -> FloatArray:
    """Quaternions (N, ..., 4) with signs chosen so neighbours along N are on one hemisphere."""
    dots = np.sum(quat[1:] * quat[:-1], axis=-1)
    sign = np.concatenate([np.ones((1, *dots.shape[1:])),
                           np.cumprod(np.where(dots < 0.0, -1.0, 1.0), axis=0)])  # fmt: skip
    return np.asarray(quat * sign[..., None], dtype=np.float64)
