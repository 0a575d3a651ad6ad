"""A synthetic dataset's raw files in C3D: ``--format c3d-markers`` or ``c3d-segments``.

Each bird becomes a rigid cluster of four markers (:data:`CLUSTER_M`, in the bird's frame,
named ``TORSO1`` ... ``HAND4``), plus one marker at each landmark, fixed where landmarks.csv
digitised it on its bird (a synthetic convenience: a real protocol puts markers on the skin and
finds joint centres by regression; here the landmark definitions of ``[markers]`` are those
markers, with no offsets). Every marker moves with its bird's sampled pose, so it carries the
tracker's noise and the digitising error, and the reconstruction can be compared with the same
truth as the Flock-of-Birds files. A C3D frame holds each bird's k-th sample at the first
bird's time (the others lag it by the generator's few milliseconds, as in a wide tracker log).
The files are written with ezc3d in metres, in the transmitter frame (dataset.toml keeps its
[transmitter]); dataset.toml gets ``kind = "c3d-markers"`` and a ``[markers]`` table, and
landmarks.csv and ``[birds]`` go (the table replaces them). With a :class:`SkinMotion` the
markers also slide on their segments (a soft-tissue artefact): the clusters are no longer rigid.
With :class:`PlugInGait` the markers are Plug-in Gait's instead (:mod:`mocapik.synth.plug_in_gait`),
and dataset.toml's [markers] is its preset.

With ``c3d-segments`` each bird's segment is written as a markerless system exports it: a 4x4
pose in the ROTATION group whose rotation is the segment's anatomical frame (parallel to ``L``
at the zero posture; the bird's sampled rotation with its true mounting taken off) and whose
origin is the bird. Each landmark is a pose of its own (the synthetic convenience again): its
segment's rotation, its origin where landmarks.csv digitised it. dataset.toml gets ``kind =
"c3d-segments"`` and a ``[segments]`` table naming them.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from mocapik.body import SEGMENT_JOINT
from mocapik.ingest.markers import PELVIS_MARKERS
from mocapik.ingest.metadata import read_spec
from mocapik.ingest.reader import read_records
from mocapik.linkage import Linkage, joint_frames
from mocapik.synth.plug_in_gait import OnBirds, markers_on_birds, pelvis_in_l
from mocapik.synth.rows import rows_by_sensor
from mocapik.synth.sensors import Mounting

# Four non-coplanar points per cluster, in the bird's frame [m].
CLUSTER_M = np.array([[0.04, 0.0, 0.0], [0.0, 0.04, 0.0], [-0.03, -0.03, 0.0],
                      [0.0, 0.0, 0.05]])  # fmt: skip


# The segment whose rotation relative to it moves a segment's skin (None: the seat's L). The
# linkage's parent, except the hand: rigid on the forearm, it slides with the elbow as the
# forearm does.
SKIN_PARENT: dict[str, str | None] = {"torso": None, "head": "torso", "upper_arm": "torso",
                                      "forearm": "upper_arm", "hand": "upper_arm"}  # fmt: skip


@dataclass(frozen=True)
class SkinMotion:
    """A soft-tissue artefact: every marker (cluster and landmark) slides on its segment.

    A marker's displacement, in its bird's frame, is ``G @ phi``: ``phi`` (3,) [rad] the
    rotation vector of its segment relative to :data:`SKIN_PARENT`'s, from the zero posture
    (so a static trial has none); ``G`` (3, 3) the marker's own, drawn per subject with
    independent N(0, m_per_rad^2 / 3) entries, so that the displacement's RMS is ``m_per_rad``
    times the angle turned. Skin moves with the posture, not at random: a cluster's rigid fit
    cannot average it away.

    Attributes:
        m_per_rad: the displacement per radian turned [m/rad].
        seed: the dataset's seed (with the subject id, it draws ``G``).
    """

    m_per_rad: float
    seed: int

    def rng(self, subject_id: str) -> np.random.Generator:
        """The draws of one subject's ``G``, one (3, 3) per marker in the order written."""
        return np.random.default_rng([self.seed, *subject_id.encode()])


@dataclass(frozen=True)
class Occlusion:
    """Optical occlusions: each marker sample is missing (NaN) with probability ``fraction``.

    With ``run_s`` 0, independent draws: a cluster of 4 sometimes shows fewer than 3 markers in
    a frame (a gap of its virtual bird) and a long run of misses is rare, as in a lab with many
    cameras. Otherwise each marker is hidden in runs of ``run_s`` on average (a two-state
    Markov chain per marker, in its stationary state at the first frame), as an arm crossing a
    camera's view hides a marker for a while.

    Attributes:
        fraction: the share of marker samples missing, in [0, 1).
        seed: the dataset's seed (the draws follow trials.csv's order).
        run_s: the mean length of a run of misses [s]; 0: independent samples.
    """

    fraction: float
    seed: int
    run_s: float = 0.0

    def rng(self) -> np.random.Generator:
        """One generator for the whole dataset, drawn in trials.csv's order."""
        return np.random.default_rng([self.seed, 0x0CC1])

    def hidden(self, rng: np.random.Generator, n_frames: int, n_markers: int,
               rate_hz: float) -> NDArray[np.bool_]:  # fmt: skip
        """Which samples (T, M) are missing, drawn from ``rng``."""
        if self.run_s <= 0.0:
            return np.asarray(rng.random((n_frames, n_markers)) < self.fraction)
        leave = min(1.0, 1.0 / max(self.run_s * rate_hz, 1.0))  # P(hidden -> seen) per frame
        enter = min(1.0, leave * self.fraction / (1.0 - self.fraction))  # stationary share
        draws = rng.random((n_frames, n_markers))
        out = np.empty((n_frames, n_markers), dtype=bool)
        out[0] = draws[0] < self.fraction
        for k in range(1, n_frames):
            out[k] = np.where(out[k - 1], draws[k] >= leave, draws[k] < enter)
        return out


def cluster_names(segment: str) -> list[str]:
    """``upper_arm`` -> ``UPPER_ARM1`` ... ``UPPER_ARM4``."""
    return [f"{segment.upper()}{k + 1}" for k in range(len(CLUSTER_M))]


@dataclass(frozen=True)
class PlugInGait:
    """Plug-in Gait's labels and places (:mod:`mocapik.synth.plug_in_gait`), not clusters.

    Attributes:
        pelvis: with LASI, RASI, LPSI and RPSI fixed to the seat (HPT from them).
        noise_m: the pelvis markers' noise per axis [m] (the tracker's, as the birds carry).
        seed: the dataset's seed (the pelvis's noise follows trials.csv's order).
    """

    pelvis: bool
    noise_m: float
    seed: int


def convert_to_c3d_markers(root: Path, skin: SkinMotion | None = None,
                           mountings: dict[str, Mounting] | None = None,
                           linkages: dict[str, Linkage] | None = None,
                           occlusion: Occlusion | None = None,
                           plug_in_gait: PlugInGait | None = None) -> None:  # fmt: skip
    """Rewrite the dataset being written at ``root`` as the c3d-markers kind (see above).

    ``skin``: the markers' soft-tissue artefact; it needs each subject's true ``mountings`` and
    ``linkages`` (the segments' rotations), as ``plug_in_gait`` does (Plug-in Gait's markers,
    placed on the subject's geometry). ``occlusion``: marker samples missing at random.
    """
    spec = read_spec(root)
    hidden = occlusion.rng() if occlusion is not None else None
    pelvis_rng = np.random.default_rng([plug_in_gait.seed if plug_in_gait else 0, 0x9E1])

    def write(c3d: Any, rows: np.ndarray, landmarks: pd.DataFrame, subject_id: str) -> None:
        per_bird, n, rot = _by_bird(rows, spec.birds)
        slide = None
        if skin is not None:
            assert mountings is not None and linkages is not None
            slide = _Slide(skin.m_per_rad, skin.rng(subject_id), _skin_angles(
                rot, spec.birds, mountings[subject_id], linkages[subject_id], spec.rot_tx_to_L))
        if plug_in_gait is None:
            on_birds = _cluster_markers(spec.birds, landmarks, spec.metres_per_unit)
        else:
            assert mountings is not None and linkages is not None
            on_birds = markers_on_birds(linkages[subject_id], mountings[subject_id])
        labels, xyz = _markers(per_bird, n, rot, on_birds, slide)
        if plug_in_gait is not None and plug_in_gait.pelvis:
            labels += list(PELVIS_MARKERS)
            xyz = np.concatenate([xyz, _pelvis(spec, n, plug_in_gait.noise_m, pelvis_rng)], axis=1)
        time_s = per_bird[min(per_bird)][:n, 0]
        if hidden is not None and occlusion is not None:
            xyz[occlusion.hidden(hidden, xyz.shape[0], xyz.shape[1], spec.sampling_hz)] = np.nan
        c3d["parameters"]["POINT"]["LABELS"]["value"] = tuple(labels)
        points = np.ones((4, len(labels), len(time_s)))
        points[:3] = np.transpose(xyz, (2, 1, 0))
        c3d["data"]["points"] = points

    table = (_markers_table(spec.birds, _landmarks(root)) if plug_in_gait is None
             else _plug_in_gait_table(plug_in_gait.pelvis))  # fmt: skip
    _rewrite(root, "c3d-markers", write, table)


def _pelvis(spec: Any, n: int, noise_m: float, rng: np.random.Generator) -> np.ndarray:
    """The seat's pelvis markers (n, 4, 3) [m] in the tx frame, with the tracker's noise."""
    pelvis_l = pelvis_in_l(spec.hip_point_m)
    pelvis_tx = (pelvis_l - spec.pos_tx_in_L_m) @ spec.rot_tx_to_L  # R^T (p - t), row-wise
    return np.asarray(pelvis_tx[None] + rng.normal(0.0, noise_m, (n, 4, 3)))


def convert_to_c3d_segments(root: Path, mountings: dict[str, Mounting],
                            linkages: dict[str, Linkage]) -> None:  # fmt: skip
    """Rewrite the dataset being written at ``root`` as the c3d-segments kind (see above).

    ``mountings`` and ``linkages``: each subject's true bird mountings and linkage (the
    anatomical frames are the joint frames the birds are fixed to, turned to ``L`` at zero).
    """
    spec = read_spec(root)

    def write(c3d: Any, rows: np.ndarray, landmarks: pd.DataFrame, subject_id: str) -> None:
        labels, poses, time_s = _segment_poses(rows, spec.birds, landmarks, spec.metres_per_unit,
                                               mountings[subject_id], linkages[subject_id])
        c3d["data"]["points"] = np.ones((4, 0, len(time_s)))
        c3d["data"]["rotations"] = np.transpose(poses, (2, 3, 1, 0))  # (4, 4, S, T)
        c3d.add_parameter("ROTATION", "LABELS", labels)
        c3d.add_parameter("ROTATION", "RATE", [float(spec.sampling_hz)])
        c3d.add_parameter("ROTATION", "USED", [len(labels)])

    _rewrite(root, "c3d-segments", write, _segments_table(spec.birds, _landmarks(root)))


def _landmarks(root: Path) -> pd.DataFrame:
    return pd.read_csv(root / "landmarks.csv", dtype={"bird": "Int64"})


def _rewrite(root: Path, kind: str, write: Callable[[Any, np.ndarray, pd.DataFrame, str], None],
             table: str) -> None:  # fmt: skip
    """Every raw file as a C3D file ``write`` fills; dataset.toml gets ``kind`` and ``table``."""
    import ezc3d

    spec = read_spec(root)
    landmarks = _landmarks(root)
    trials = pd.read_csv(root / "trials.csv", dtype=str, keep_default_na=False)
    for k, row in trials.iterrows():
        path = root / str(row["file"])
        rows, _ = read_records(path, spec)
        c3d = ezc3d.c3d()
        c3d["parameters"]["POINT"]["RATE"]["value"] = [float(spec.sampling_hz)]
        c3d["parameters"]["POINT"]["UNITS"]["value"] = ["m"]
        subject_id = str(row["subject_id"])
        write(c3d, rows, landmarks[landmarks["subject_id"] == subject_id], subject_id)
        out = path.with_suffix(".c3d")
        c3d.write(str(out))
        path.unlink()
        trials.loc[k, "file"] = out.relative_to(root).as_posix()
    trials.to_csv(root / "trials.csv", index=False, lineterminator="\n")
    (root / "landmarks.csv").unlink()
    toml = (root / "dataset.toml").read_text("utf-8")
    toml = re.sub(r'kind = "flock-of-birds"', f'kind = "{kind}"', toml, count=1)
    toml = toml.replace('euler = "zyx"\n', "")
    toml = re.sub(r"\[birds\]\n(?:\d+ = \"\w+\"\n)+\n?", "", toml)
    (root / "dataset.toml").write_text(toml + table, "utf-8")


def _by_bird(rows: np.ndarray, birds: dict[int, str],
             ) -> tuple[dict[int, np.ndarray], int, dict[int, np.ndarray]]:  # fmt: skip
    """Each bird's rows, the frames all birds have, and each bird's rotations in them.

    The rows in time order; the frames: the first n of each bird's (a C3D frame: the k-th);
    the rotations (n, 3, 3) in the tx frame, NaN in a dropout.
    """
    _, mine, n = rows_by_sensor(rows)
    per_bird = {b: rows[mine[b]] for b in sorted(birds)}
    return per_bird, n, {b: _bird_rotations(r[:n, 5:9]) for b, r in per_bird.items()}


def _segment_poses(rows: np.ndarray, birds: dict[int, str], landmarks: pd.DataFrame,
                   metres_per_unit: float, mounting: Mounting,
                   linkage: Linkage) -> tuple[list[str], np.ndarray, np.ndarray]:  # fmt: skip
    """Pose labels, 4x4 poses (T, S, 4, 4) [m] (tx frame) and times (T,)."""
    per_bird, n, rot_birds = _by_bird(rows, birds)
    anatomical = _anatomical_rotations(rot_birds, birds, mounting, linkage)
    labels: list[str] = []
    poses: list[np.ndarray] = []
    for b, r in per_bird.items():
        rot_bird = rot_birds[b]
        rot = anatomical[birds[b]]
        on_bird = landmarks[landmarks["bird"] == b]
        local = [np.zeros(3)] + [np.array([lm.x, lm.y, lm.z], dtype=np.float64) * metres_per_unit
                                 for lm in on_bird.itertuples(index=False)]  # fmt: skip
        labels += [birds[b]] + [str(name) for name in on_bird["landmark"]]
        for p in local:
            pose = np.zeros((n, 4, 4))
            pose[:, :3, :3] = rot
            pose[:, :3, 3] = r[:n, 2:5] + rot_bird @ p
            pose[:, 3, 3] = 1.0
            poses.append(pose)
    return labels, np.stack(poses, axis=1), per_bird[min(per_bird)][:n, 0]


def _bird_rotations(quat: np.ndarray) -> np.ndarray:
    """(n, 3, 3) from scalar-last quaternions (n, 4); NaN where a sample is missing."""
    from scipy.spatial.transform import Rotation

    finite = np.all(np.isfinite(quat), axis=1)
    rot = np.full((len(quat), 3, 3), np.nan)
    rot[finite] = Rotation.from_quat(quat[finite]).as_matrix()
    return rot


def _anatomical_rotations(rot_birds: dict[int, np.ndarray], birds: dict[int, str],
                          mounting: Mounting,
                          linkage: Linkage) -> dict[str, np.ndarray]:  # fmt: skip
    """Each bird's segment's anatomical rotation, (n, 3, 3) in the tx frame.

    From the birds' rotations ``rot_birds`` (:func:`_by_bird`). ``R_joint = R_bird R_mount^T``;
    anatomical: ``R_joint R_joint(zero)^T``, so that at the zero posture every segment's is the
    same: L's axes.
    """
    _, rot_j0 = joint_frames(linkage, np.zeros(14))
    out = {}
    for b, rot in rot_birds.items():
        to_anatomical = mounting.rot_bird_to_segment[b].T @ rot_j0[SEGMENT_JOINT[birds[b]]].T
        out[birds[b]] = rot @ to_anatomical
    return out


def _skin_angles(rot_birds: dict[int, np.ndarray], birds: dict[int, str], mounting: Mounting,
                 linkage: Linkage, rot_tx_to_L: np.ndarray) -> dict[int, np.ndarray]:  # fmt: skip
    """Per bird, ``phi`` (T, 3) [rad] of :class:`SkinMotion` (NaN where a pose is missing).

    From the birds' rotations ``rot_birds`` (:func:`_by_bird`).
    """
    from scipy.spatial.transform import Rotation

    anatomical = _anatomical_rotations(rot_birds, birds, mounting, linkage)
    n = len(next(iter(rot_birds.values())))
    seat = np.broadcast_to(np.asarray(rot_tx_to_L).T, (n, 3, 3))  # L's axes in the tx frame
    out = {}
    for b in rot_birds:
        parent = SKIN_PARENT[birds[b]]
        base = anatomical.get(parent, seat) if parent is not None else seat
        relative = np.swapaxes(base, -1, -2) @ anatomical[birds[b]]
        finite = np.all(np.isfinite(relative), axis=(1, 2))
        phi = np.full((n, 3), np.nan)
        phi[finite] = Rotation.from_matrix(relative[finite]).as_rotvec()
        out[b] = phi
    return out


@dataclass(frozen=True)
class _Slide:
    """One subject's :class:`SkinMotion` in one trial: its draws and each bird's angles."""

    m_per_rad: float
    rng: np.random.Generator
    phi: dict[int, np.ndarray]

    def local(self, bird: int, points: list[np.ndarray]) -> np.ndarray:
        """(T, P, 3): ``points`` on ``bird`` (in its frame) moved by the skin, per sample."""
        gain = self.rng.normal(0.0, self.m_per_rad / np.sqrt(3.0), (len(points), 3, 3))
        slid = np.einsum("pab,tb->tpa", gain, self.phi[bird])
        return np.asarray(np.asarray(points)[None] + slid)


def _cluster_markers(birds: dict[int, str], landmarks: pd.DataFrame,
                     metres_per_unit: float) -> OnBirds:  # fmt: skip
    """Per bird, its cluster's and its landmarks' labels and positions in its frame [m]."""
    out = {}
    for b, segment in birds.items():
        labels, local = cluster_names(segment), [*CLUSTER_M]
        for lm in landmarks[landmarks["bird"] == b].itertuples(index=False):
            labels.append(str(lm.landmark))
            local.append(np.array([lm.x, lm.y, lm.z], dtype=np.float64) * metres_per_unit)
        out[b] = (labels, local)
    return out


def _markers(per_bird: dict[int, np.ndarray], n: int, rot_birds: dict[int, np.ndarray],
             on_birds: OnBirds,
             slide: _Slide | None = None) -> tuple[list[str], np.ndarray]:  # fmt: skip
    """Marker labels and positions (T, M, 3) [m] (tx frame, NaN for a dropout).

    From the birds' rows and rotations (:func:`_by_bird`) and each bird's markers in its frame
    (``on_birds``: labels, positions [m]).
    """
    labels: list[str] = []
    columns: list[np.ndarray] = []
    for b, r in per_bird.items():
        pos = r[:n, 2:5]
        rot = rot_birds[b]
        labels += on_birds[b][0]
        local = on_birds[b][1]
        if slide is None:
            columns += [pos + np.einsum("tab,b->ta", rot, p) for p in local]
        else:
            moved = slide.local(b, local)
            columns += [pos + np.einsum("tab,tb->ta", rot, moved[:, k])
                        for k in range(len(local))]  # fmt: skip
    return labels, np.stack(columns, axis=1)


def _markers_table(birds: dict[int, str], landmarks: pd.DataFrame) -> str:
    """dataset.toml's [markers]: the clusters, each landmark its own marker, HPT the seat's."""
    lines = ["", "[markers]", 'preset = "none"', "pelvis = []", "", "[markers.clusters]"]
    lines += [f"{seg} = {cluster_names(seg)!r}".replace("'", '"') for seg in birds.values()]
    lines += ["", "[markers.landmarks]"]
    names = sorted(set(landmarks["landmark"].dropna().astype(str)) - {"HPT"})
    lines += [f'{name} = "{name}"' for name in names]
    return "\n".join(lines) + "\n"


def _plug_in_gait_table(pelvis: bool) -> str:
    """dataset.toml's [markers]: the Plug-in Gait preset, with or without the pelvis's markers."""
    lines = ["", "[markers]", 'preset = "plug-in-gait"']
    if not pelvis:
        lines.append("pelvis = []")
    return "\n".join(lines) + "\n"


def _segments_table(birds: dict[int, str], landmarks: pd.DataFrame) -> str:
    """dataset.toml's [segments]: the birds' segments, each landmark its own pose's origin."""
    lines = ["", "[segments]", 'preset = "none"', 'pelvis = ""', "", "[segments.segments]"]
    lines += [f'{seg} = "{seg}"' for seg in birds.values()]
    lines += ["", "[segments.landmarks]"]
    names = sorted(set(landmarks["landmark"].dropna().astype(str)) - {"HPT"})
    lines += [f'{name} = "{name}"' for name in names]
    return "\n".join(lines) + "\n"
