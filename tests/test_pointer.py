"""Landmarks probed with a pointer in pointer trials (kind c3d-markers, [markers.pointer])."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.spatial.transform import Rotation

from .conftest import DETERMINED, truth_errors

WAND = ["WAND1", "WAND2", "WAND3", "WAND4"]
SHAPE_M = [[0.0, 0.0, 0.10], [0.03, 0.0, 0.16], [-0.03, 0.0, 0.22], [0.0, 0.03, 0.28]]
POINTER_TOML = (f'\n[markers.pointer]\nmarkers = {WAND!r}\nshape_m = {SHAPE_M!r}\n'
                "tip_m = [0.0, 0.0, 0.0]\n").replace("'", '"')  # fmt: skip


def _write_pointer_trial(static: Path, out: Path, landmark: str, seed: int) -> None:
    """The static trial with a wand held on ``landmark``'s marker: its tip there each frame."""
    import ezc3d

    held = ezc3d.c3d(str(static))
    labels = list(held["parameters"]["POINT"]["LABELS"]["value"])
    points = held["data"]["points"]
    tip = points[:3, labels.index(landmark)].T  # (T, 3)
    turn = Rotation.random(random_state=seed).as_matrix()
    rng = np.random.default_rng(seed)
    wand = tip[:, None] + (np.asarray(SHAPE_M) @ turn.T)[None]
    wand += rng.normal(0.0, 0.0005, wand.shape)  # half a millimetre of marker noise
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = held["parameters"]["POINT"]["RATE"]["value"]
    c3d["parameters"]["POINT"]["UNITS"]["value"] = ["m"]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = tuple(labels + WAND)
    new = np.ones((4, len(labels) + len(WAND), points.shape[2]))
    new[:, : len(labels)] = points
    new[:3, len(labels):] = np.transpose(wand, (2, 1, 0))
    c3d["data"]["points"] = new
    c3d.write(str(out))


def _probe(root: Path, landmark: str) -> None:
    trials = pd.read_csv(root / "trials.csv", dtype=str, keep_default_na=False)
    rows = []
    for k, sid in enumerate(sorted(set(trials["subject_id"]))):
        file = f"raw/{sid}/pointer_{landmark}.c3d"
        _write_pointer_trial(root / "raw" / sid / "static.c3d", root / file, landmark, k)
        rows.append({"subject_id": sid, "trial_id": f"pointer_{landmark}", "file": file,
                     "kind": "pointer", "landmark": landmark})  # fmt: skip
    pd.concat([trials, pd.DataFrame(rows)]).fillna("").to_csv(root / "trials.csv", index=False)
    toml = (root / "dataset.toml").read_text()
    toml = toml.replace(f'{landmark} = "{landmark}"', f"{landmark} = {{ pointer = true }}")
    (root / "dataset.toml").write_text(toml + POINTER_TOML)


@pytest.fixture(scope="module")
def markers_and_probed(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    from mocapik.synth import SynthOptions, generate, write_dataset

    roots = []
    for name in ("markers", "probed"):
        root = tmp_path_factory.mktemp("pointer") / name
        write_dataset(generate(SynthOptions(subjects=2, repetitions=1, geometry="departing",
                                            static=True, seed=4, format="c3d-markers")), root)
        roots.append(root)
    _probe(roots[1], "EJC")
    return roots[0], roots[1]


def test_a_probed_landmark_sits_where_its_marker_was_and_reconstructs_as_well(
        markers_and_probed: tuple[Path, Path]) -> None:  # fmt: skip
    from mocapik.ingest.load import subject_tasks

    by_marker, probed = markers_and_probed
    assert 'EJC = { pointer = true }' in (probed / "dataset.toml").read_text()
    rms0, head0, ing0, _ = truth_errors(by_marker)
    rms, head, ing, rec = truth_errors(probed)
    assert len(ing.trials) == 56 and not ing.problems
    assert ing.dataset.n_pointer_listed == 2 and len(ing.dataset.pointer_trials) == 2
    # The wand's tip touched the EJC marker: the probed place is that marker's, to within the
    # wand's half-millimetre noise (the calibration's EJC, from the static trials).
    both = [c.set_index(["subject_id", "landmark"]) for c in (ing0.calibration, ing.calibration)]
    for sid in ("S01", "S02"):
        a, b = (c.loc[(sid, "EJC"), ["x_mm", "y_mm", "z_mm"]].to_numpy(float) for c in both)
        assert np.linalg.norm(a - b) < 1.0, (sid, a, b)
    assert max(rms[j] for j in DETERMINED) < 1.5, rms
    for joint in DETERMINED:
        assert abs(rms[joint] - rms0[joint]) < 0.1, (joint, rms[joint], rms0[joint])
    assert abs(head - head0) < 0.1 and np.median(rec.residual_rms_mm) < 2.0
    work = subject_tasks(probed)
    assert work.tasks[0].pointer_rows["landmark"].tolist() == ["EJC"]


def test_a_probed_landmark_without_its_pointer_trial_sets_the_subject_aside(
        markers_and_probed: tuple[Path, Path], tmp_path: Path) -> None:  # fmt: skip
    import shutil

    from mocapik.ingest.load import ingest

    root = tmp_path / "probed"
    shutil.copytree(markers_and_probed[1], root)
    trials = pd.read_csv(root / "trials.csv", dtype=str, keep_default_na=False)
    trials = trials[~((trials["subject_id"] == "S02") & (trials["kind"] == "pointer"))]
    trials.to_csv(root / "trials.csv", index=False)
    (root / "raw" / "S02" / "pointer_EJC.c3d").unlink()
    ing = ingest(root)
    assert {t.subject_id for t in ing.trials} == {"S01"}
    reasons = {p.message for p in ing.problems if p.subject_id == "S02"}
    assert any("EJC is probed with a pointer ([markers.landmarks]), but the subject has no "
               "pointer trial for it" in r for r in reasons), reasons


def test_a_pointer_trial_that_cannot_be_is_refused_by_its_row(
        markers_and_probed: tuple[Path, Path], tmp_path: Path) -> None:  # fmt: skip
    import shutil

    from mocapik.ingest.metadata import read_dataset

    root = tmp_path / "probed"
    shutil.copytree(markers_and_probed[1], root)
    trials = pd.read_csv(root / "trials.csv", dtype=str, keep_default_na=False)
    trials.loc[trials["kind"] == "pointer", "landmark"] = ["GH", "EJC"]
    trials.to_csv(root / "trials.csv", index=False)
    ds = read_dataset(root)
    wrong = [p for p in ds.problems if p.column == "landmark"]
    assert len(wrong) == 1 and "landmark 'GH' of a pointer trial must be one" in wrong[0].message
    assert "the probed ones are EJC" in wrong[0].message


@pytest.mark.parametrize(("table", "message"), [
    ({"landmarks": {"EJC": {"pointer": True}}}, "there is no \\[markers.pointer\\]"),
    ({"pointer": {"markers": ["A", "B"], "shape_m": [], "tip_m": [0, 0, 0]}}, "3 or more"),
    ({"pointer": {"markers": ["A", "B", "C"], "shape_m": [[0, 0, 0], [0, 0, 1]],
                  "tip_m": [0, 0, 0]}}, "each of its 3 markers"),
    ({"pointer": {"markers": ["A", "B", "C"], "shape_m": [[0, 0, 0], [0, 0, 1], [0, 0, 2]],
                  "tip_m": [0, 0, 0]}}, "lie on a line"),
    ({"pointer": {"markers": ["A", "B", "C"], "shape_m": [[0, 0, 0], [0, 1, 0], [1, 0, 0]],
                  "tip": [0, 0, 0]}}, "unknown key"),
])  # fmt: skip
def test_the_pointer_table_is_checked(table: dict[str, object], message: str) -> None:
    from mocapik.ingest.markers import MarkerError, marker_spec

    with pytest.raises(MarkerError, match=message):
        marker_spec(table)
