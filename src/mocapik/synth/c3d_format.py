"""A synthetic dataset's raw files as optical markers in C3D (``--format c3d-markers``).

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
landmarks.csv and ``[birds]`` go (the table replaces them).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd

from mocapik.ingest.metadata import read_spec
from mocapik.ingest.reader import read_records

# Four non-coplanar points per cluster, in the bird's frame [m].
CLUSTER_M = np.array([[0.04, 0.0, 0.0], [0.0, 0.04, 0.0], [-0.03, -0.03, 0.0],
                      [0.0, 0.0, 0.05]])  # fmt: skip


def cluster_names(segment: str) -> list[str]:
    """``upper_arm`` -> ``UPPER_ARM1`` ... ``UPPER_ARM4``."""
    return [f"{segment.upper()}{k + 1}" for k in range(len(CLUSTER_M))]


def convert_to_c3d_markers(root: Path) -> None:
    """Rewrite the dataset being written at ``root`` as the c3d-markers kind (see above)."""
    import ezc3d

    spec = read_spec(root)
    unit = spec.metres_per_unit
    landmarks = pd.read_csv(root / "landmarks.csv", dtype={"bird": "Int64"})
    trials = pd.read_csv(root / "trials.csv", dtype=str, keep_default_na=False)
    for k, row in trials.iterrows():
        path = root / str(row["file"])
        rows, _ = read_records(path, spec)
        mine = landmarks[landmarks["subject_id"] == row["subject_id"]]
        labels, xyz, time_s = _markers(rows, spec.birds, mine, unit)
        c3d = ezc3d.c3d()
        c3d["parameters"]["POINT"]["RATE"]["value"] = [float(spec.sampling_hz)]
        c3d["parameters"]["POINT"]["LABELS"]["value"] = tuple(labels)
        c3d["parameters"]["POINT"]["UNITS"]["value"] = ["m"]
        points = np.ones((4, len(labels), len(time_s)))
        points[:3] = np.transpose(xyz, (2, 1, 0))
        c3d["data"]["points"] = points
        out = path.with_suffix(".c3d")
        c3d.write(str(out))
        path.unlink()
        trials.loc[k, "file"] = out.relative_to(root).as_posix()
    trials.to_csv(root / "trials.csv", index=False, lineterminator="\n")
    (root / "landmarks.csv").unlink()
    toml = (root / "dataset.toml").read_text("utf-8")
    toml = re.sub(r'kind = "flock-of-birds"', 'kind = "c3d-markers"', toml, count=1)
    toml = toml.replace('euler = "zyx"\n', "")
    toml = re.sub(r"\[birds\]\n(?:\d+ = \"\w+\"\n)+\n?", "", toml)
    (root / "dataset.toml").write_text(toml + _markers_table(spec.birds, landmarks), "utf-8")


def _markers(rows: np.ndarray, birds: dict[int, str], landmarks: pd.DataFrame,
             metres_per_unit: float) -> tuple[list[str], np.ndarray, np.ndarray]:  # fmt: skip
    """Marker labels, positions (T, M, 3) [m] (tx frame, NaN for a dropout) and times (T,)."""
    from scipy.spatial.transform import Rotation

    per_bird = {b: rows[rows[:, 1] == b] for b in sorted(birds)}
    for b in per_bird:
        per_bird[b] = per_bird[b][np.argsort(per_bird[b][:, 0], kind="stable")]
    n = min(len(r) for r in per_bird.values())
    labels: list[str] = []
    columns: list[np.ndarray] = []
    for b, r in per_bird.items():
        pos = r[:n, 2:5]
        finite = np.all(np.isfinite(r[:n, 5:9]), axis=1)
        rot = np.full((n, 3, 3), np.nan)
        rot[finite] = Rotation.from_quat(r[:n, 5:9][finite]).as_matrix()
        local = [*CLUSTER_M]
        labels += cluster_names(birds[b])
        on_bird = landmarks[landmarks["bird"] == b]
        for lm in on_bird.itertuples(index=False):
            labels.append(str(lm.landmark))
            local.append(np.array([lm.x, lm.y, lm.z], dtype=np.float64) * metres_per_unit)
        columns += [pos + np.einsum("tab,b->ta", rot, p) for p in local]
    return labels, np.stack(columns, axis=1), per_bird[min(per_bird)][:n, 0]


def _markers_table(birds: dict[int, str], landmarks: pd.DataFrame) -> str:
    """dataset.toml's [markers]: the clusters, each landmark its own marker, HPT the seat's."""
    lines = ["", "[markers]", 'preset = "none"', "pelvis = []", "", "[markers.clusters]"]
    lines += [f"{seg} = {cluster_names(seg)!r}".replace("'", '"') for seg in birds.values()]
    lines += ["", "[markers.landmarks]"]
    names = sorted(set(landmarks["landmark"].dropna().astype(str)) - {"HPT"})
    lines += [f'{name} = "{name}"' for name in names]
    return "\n".join(lines) + "\n"
