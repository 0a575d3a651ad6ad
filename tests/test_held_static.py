"""A static trial held seated, not in the zero posture (issue 31, item 4).

The same subjects and reaches with their static trial held upright (the zero posture) or
seated (leaning forward, upper arm forward, elbow at 75 degrees, head down), against the known
truth. Each test here failed on the main of 2026-12-23 (8a3d6c1): it took any static trial
for the zero posture.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from mocapik.body import SEGMENT_JOINT
from mocapik.ingest.load import ingest
from mocapik.ingest.problems import quarantine_frame
from mocapik.joints import JOINT_NAMES
from mocapik.linkage import joint_frames
from mocapik.reconstruct.solve import reconstruct
from mocapik.synth import SynthOptions, generate, write_dataset
from mocapik.synth.dataset import static_q_rad
from tests.conftest import quarantine_checked

# The joints whose accuracy the tests hold (the neck-head split is decided by a prior).
ARM_AND_TRUNK = ("torso_extension", "torso_lateral_bend", "torso_axial_rotation",
                 "clavicle_horizontal", "clavicle_vertical", "elbow_flexion",
                 "neck_vertical")  # fmt: skip
SHOULDER = ("shoulder_flexion", "shoulder_abduction", "upperarm_axial_rotation")
TORSO, UPPER_ARM = SEGMENT_JOINT["torso"], SEGMENT_JOINT["upper_arm"]  # their joint frames


def _options(posture: str, **extra: Any) -> SynthOptions:
    """The held-static datasets' options; ``extra`` adds to them or replaces them (``seed``)."""
    chosen: dict[str, Any] = {"subjects": 2, "repetitions": 1, "geometry": "departing",
                              "static": True, "static_posture": posture, "seed": 4}
    return SynthOptions(**{**chosen, **extra})


def _write(tmp: pytest.TempPathFactory, posture: str, **extra: Any) -> Path:
    out = tmp.mktemp("held") / posture
    write_dataset(generate(_options(posture, **extra)), out)
    return out


def _polar(m: np.ndarray) -> np.ndarray:
    """The rotation nearest ``m`` (3, 3)."""
    u, _, vt = np.linalg.svd(m)
    return np.asarray(u @ np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt))]) @ vt)


def _beyond_a_convention_deg(est: np.ndarray, true: np.ndarray) -> float:
    """RMS angle [deg] of ``est`` (T, 3, 3) against ``B true A``, the constant rotations A and
    B that fit best: a segment's orientation in its parent's with each one's zero removed.

    Constant angle offsets remove a different zero from a hinge, not from a 3-DOF joint: there
    a different zero of the child's frame (A) or the parent's (B) changes every angle by an
    amount that varies with the posture. Both are constant rotations, fitted here by
    alternating orthogonal Procrustes.
    """
    a, b = np.eye(3), np.eye(3)
    for _ in range(50):
        b = _polar(np.einsum("tij,tkj->ik", est, true @ a))
        a = _polar(np.einsum("tji,tjk->ik", b @ true, est))
    left = np.swapaxes(b @ true @ a, 1, 2) @ est
    cos = np.clip((np.trace(left, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    return float(np.degrees(np.sqrt(np.mean(np.arccos(cos) ** 2))))


@pytest.fixture(scope="module")
def upright(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _write(tmp_path_factory, "zero")


@pytest.fixture(scope="module")
def seated(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _write(tmp_path_factory, "seated")


def _scores(root: Path, **extra: Any) -> dict[str, Any]:
    """Per joint RMS error [deg] against the truth, raw and with each subject's mean error
    removed (the zero as a convention); the median landmark residual [mm]; the calibration.
    ``extra``: the synthetic options the dataset was written with besides :func:`_options`."""
    ing = ingest(root)
    rec = reconstruct(ing.trials, ing.anthropometry, ing.dataset.spec.birds)
    truth = pd.read_parquet(root / "truth" / "joint_angles.parquet")
    posture = "seated" if "seated" in root.name else "zero"
    true_linkage = {s.subject_id: s.linkage
                    for s in generate(_options(posture, **extra)).subjects}  # fmt: skip
    errors = []
    upper_arm: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    for k, t in enumerate(ing.trials):
        tr = truth[(truth.subject_id == t.subject_id) & (truth.trial_id == t.trial_id)]
        q_true = np.stack([np.interp(t.poses.time_s, tr.time_s, tr[c]) for c in JOINT_NAMES], 1)
        q = rec.q_rad[rec.trial_start[k]:rec.trial_start[k + 1]]
        frame = pd.DataFrame(np.degrees(q - q_true), columns=list(JOINT_NAMES))
        frame["subject_id"] = t.subject_id
        errors.append(frame)
        _, est = joint_frames(rec.linkages[t.subject_id], q)
        _, true = joint_frames(true_linkage[t.subject_id], q_true)
        upper_arm.setdefault(t.subject_id, []).append(
            (np.swapaxes(est[:, TORSO], 1, 2) @ est[:, UPPER_ARM],
             np.swapaxes(true[:, TORSO], 1, 2) @ true[:, UPPER_ARM]))  # fmt: skip
    e = pd.concat(errors, ignore_index=True)
    shoulder = [_beyond_a_convention_deg(np.concatenate([p[0] for p in pairs]),
                                         np.concatenate([p[1] for p in pairs]))
                for pairs in upper_arm.values()]  # fmt: skip
    centred = e[list(JOINT_NAMES)] - e.groupby("subject_id")[list(JOINT_NAMES)].transform("mean")
    return {
        "raw": {n: float(np.sqrt(np.mean(e[n] ** 2))) for n in JOINT_NAMES},
        "centred": {n: float(np.sqrt(np.mean(centred[n] ** 2))) for n in JOINT_NAMES},
        "shoulder_deg": max(shoulder),  # the upper arm in the torso, each zero removed
        "residual_mm": float(np.median(rec.residual_rms_mm)),
        "calibration": ing.calibration,
        "problems": quarantine_frame(ing.problems),
    }


def _declare(root: Path, out: Path, joints: tuple[str, ...] = JOINT_NAMES) -> Path:
    shutil.copytree(root, out)
    trials = pd.read_csv(out / "trials.csv", dtype=str, keep_default_na=False)
    held = np.degrees(static_q_rad("seated"))
    for name in joints:
        trials[f"{name}_deg"] = ""
        value = repr(float(held[JOINT_NAMES.index(name)]))
        trials.loc[trials.kind == "static", f"{name}_deg"] = value
    trials.to_csv(out / "trials.csv", index=False)
    return out


def test_the_synthetic_static_holds_the_posture_asked_and_says_so(seated: Path) -> None:
    trials = pd.read_csv(seated / "trials.csv", dtype=str, keep_default_na=False)
    assert set(trials[trials.kind == "static"].posture) == {"held"}
    assert set(trials[trials.kind == "reach"].posture) == {""}
    generator = (seated / "truth" / "generator.toml").read_text()
    assert 'static_posture = "seated"' in generator


def test_declared_angles_calibrate_as_well_as_a_zero_posture_static(
    upright: Path, seated: Path, tmp_path: Path
) -> None:
    zero = _scores(upright)
    held = _scores(_declare(seated, tmp_path / "declared"))
    assert set(held["calibration"].static_posture) == {
        "held: every angle declared (the zero is the lab's)"}
    assert held["residual_mm"] <= zero["residual_mm"] + 0.5
    for name in ARM_AND_TRUNK + SHOULDER:
        assert held["raw"][name] <= zero["raw"][name] + 0.5, (name, held["raw"], zero["raw"])


def test_a_seated_static_gives_the_geometry_with_the_templates_zero(
    upright: Path, seated: Path
) -> None:
    zero = _scores(upright)
    held = _scores(seated)
    assert not len(held["problems"])
    notes = set(held["calibration"].static_posture)
    assert notes == {"held: solved segment by segment against the template's directions, the "
                     "upper arm's axial rotation by the elbow's axis in the reaches (the zero is "
                     "the template's)"}, notes
    # The geometry is right: the landmarks fit as well as with the zero-posture static.
    assert held["residual_mm"] <= zero["residual_mm"] + 0.5, (held["residual_mm"],
                                                              zero["residual_mm"])
    # The zero is a convention: each subject's constant offset removed, the trunk, clavicle,
    # elbow and neck within 1.5 degrees RMS.
    for name in ARM_AND_TRUNK:
        assert held["centred"][name] <= 1.5, (name, held["centred"])
    # The shoulder: flexion, abduction and axial rotation 0.45, 0.79 and 0.89 here (2.2, 0.6
    # and 4.4 while the arm's landmarks were fitted where they sit rather than from GH: the
    # template's GH, 6 cm off this subject's, bent the held elbow to 88 degrees, not 75). The
    # upper arm's orientation in the torso, each one's zero removed as a constant rotation, is
    # within 0.82 degrees RMS of the truth (0.34 upright). What the angles' offsets cannot
    # remove is the different zero itself, which the held posture cannot tell from flexion and
    # abduction: the truth's zero is the synthetic subject's own arm hang, the run's the
    # template's.
    assert held["centred"]["shoulder_flexion"] <= 2.5, held["centred"]
    assert held["centred"]["shoulder_abduction"] <= 2.5, held["centred"]
    assert held["centred"]["upperarm_axial_rotation"] <= 2.5, held["centred"]
    # The elbow is a hinge whose zero, the arm straight in its plane, is the truth's too: no
    # convention to remove. Measured: 1.8 degrees RMS (9.5 before).
    assert held["raw"]["elbow_flexion"] <= 2.5, held["raw"]
    assert held["shoulder_deg"] <= 1.0, held["shoulder_deg"]
    assert held["shoulder_deg"] <= zero["shoulder_deg"] + 0.5, (held["shoulder_deg"],
                                                                zero["shoulder_deg"])


def test_a_t_pose_static_calibrates_the_straight_arm(upright: Path, tmp_path: Path) -> None:
    """The T-pose many labs calibrate in: the straight arm abducted 90 degrees, where shoulder
    flexion and axial rotation turn about one line, so the landmarks cannot tell an upper arm
    turned half a turn about it. Old main signed the elbow's axis from the zero posture, square
    to it there: one subject's arm came out flexed 180 degrees and turned back (median residual
    37 mm, the shoulder 44 degrees off). With the elbow declared straight it dropped the axis
    altogether (15 mm, 39 degrees)."""
    root = tmp_path / "t-pose"
    write_dataset(generate(_options("t-pose")), root)
    zero, held = _scores(upright), _scores(root)
    assert not len(held["problems"])
    # Measured: 1.76 mm (0.95 with the zero-posture static); the shoulder 0.81 degrees (0.34).
    assert held["residual_mm"] <= zero["residual_mm"] + 1.0, (held["residual_mm"],
                                                              zero["residual_mm"])
    assert held["shoulder_deg"] <= 1.0, held["shoulder_deg"]
    for name in ARM_AND_TRUNK + SHOULDER:  # measured: 0.14-0.79
        assert held["centred"][name] <= 1.5, (name, held["centred"])
    trials = pd.read_csv(root / "trials.csv", dtype=str, keep_default_na=False)
    trials["elbow_flexion_deg"] = np.where(trials.kind == "static", "0.0", "")
    trials.to_csv(root / "trials.csv", index=False)
    elbow_known = _scores(root)  # measured: 2.67 mm, the shoulder 4.2 degrees
    assert elbow_known["residual_mm"] <= 4.0, elbow_known["residual_mm"]
    assert elbow_known["shoulder_deg"] <= 6.0, elbow_known["shoulder_deg"]


@pytest.mark.parametrize("seed", [2, 20])
def test_a_t_pose_near_the_shoulders_gimbal_lock_calibrates_other_subjects(
        tmp_path_factory: pytest.TempPathFactory, seed: int) -> None:  # fmt: skip
    """With the arm held out sideways, shoulder flexion and axial rotation turn about one line
    (the Euler angles' gimbal lock), and an arm whose own hang departs from the template's by
    a few degrees forward is there only at flexion near 90 degrees. Old main started the held
    solve at zero flexion and stopped in the valley, the arm a few degrees off: median
    residuals 9.3 and 4.5 mm on these seeds' subjects (0.55 and 0.58 with a zero-posture
    static), up to 28 mm at one subject's fingertip."""
    zero = _scores(_write(tmp_path_factory, "zero", seed=seed), seed=seed)
    held = _scores(_write(tmp_path_factory, "t-pose", seed=seed), seed=seed)
    assert not len(held["problems"])
    # Measured: 0.95 and 1.41 mm; the upper arm in the torso 1.36 and 0.88 degrees.
    assert held["residual_mm"] <= zero["residual_mm"] + 1.0, (held["residual_mm"],
                                                              zero["residual_mm"])
    assert held["shoulder_deg"] <= 1.5, held["shoulder_deg"]
    for name in ARM_AND_TRUNK + SHOULDER:  # measured: 0.1-2.3, upperarm_axial_rotation the worst
        assert held["centred"][name] <= 2.5, (name, held["centred"])


@pytest.mark.parametrize("seed", [4, 20, 1])
def test_plug_in_gaits_offsets_turn_with_a_held_static(tmp_path_factory: pytest.TempPathFactory,
                                                     seed: int) -> None:  # fmt: skip
    """Plug-in Gait's landmarks sit off their markers (EJC medial of RELB, GH below RSHO, the
    head's below its markers), offsets given in the segments' axes at the zero posture. Old
    main placed them in L's axes at any static: held seated, 5.1 mm median residual and the
    shoulder 14 degrees RMS off (offsets removed); in a T-pose, 19 mm. The head's offsets then
    turned with its angle solved against the template's head, a convention: on seeds 20 and 1
    (a subject's eye-to-tragion line 19 degrees off the template's) 5.81 and 5.32 mm against
    0.98 and 0.86, until the head's turn came from its pivot in the reaches (head_pivot.py)."""
    pig = {"format": "c3d-markers", "marker_set": "plug-in-gait", "seed": seed}
    zero = _scores(_write(tmp_path_factory, "zero", **pig), **pig)
    # Measured seated (seeds 4, 20, 1): 0.88, 0.65, 0.78 mm against 0.79, 0.98, 0.86; the
    # upper arm in the torso 0.68, 0.65, 0.88 degrees. T-pose: 1.06, 1.17, 0.93 mm (2.6, 4.7
    # and 2.5 before the acromion distance was taken back to zero), 0.67, 1.14, 0.85 degrees.
    for posture, shoulder_deg in (("seated", 1.0), ("t-pose", 1.25)):
        held = _scores(_write(tmp_path_factory, posture, **pig), **pig)
        assert not len(held["problems"])
        assert held["residual_mm"] <= zero["residual_mm"] + 0.5, (posture, held["residual_mm"],
                                                                  zero["residual_mm"])
        assert held["shoulder_deg"] <= shoulder_deg, (posture, held["shoulder_deg"])
        if posture == "seated":  # the head held down: its offsets' turn is said, per subject
            said = held["calibration"].drop_duplicates("subject_id").static_posture
            assert said.str.contains(r"; the head's offsets turned [+-]\d+\.\d degrees about "
                                     "its left-right axis past the head solved").all(), said
        for name in ARM_AND_TRUNK + SHOULDER:  # measured: up to 1.03, neck_vertical up to 1.66
            limit = 2.5 if name == "neck_vertical" else 1.5
            assert held["centred"][name] <= limit, (posture, name, held["centred"])


def test_a_held_statics_links_take_the_reaches_lengths(tmp_path_factory: pytest.TempPathFactory,
                                                       ) -> None:  # fmt: skip
    """Plug-in Gait's HNJ (9 cm below the head markers) rides on the head 2-3 cm off the
    head-neck joint, so its distance from T1 changes with the head's angle on the neck. Held
    seated (head 15 degrees down on the neck), every angle declared, seed 20: old main took
    the neck 4.9 and 6.4 mm longer than the reaches' median and fitted at 2.65 mm median
    residual, against 0.98 with the same subjects' zero-posture static."""
    from mocapik.joints import LANDMARKS

    pig = {"format": "c3d-markers", "marker_set": "plug-in-gait", "seed": 20}
    seated = _write(tmp_path_factory, "seated", **pig)
    root = _declare(seated, seated.parent / "seated_declared")
    ing = ingest(root)
    t1, hnj = LANDMARKS.index("T1"), LANDMARKS.index("HNJ")
    for sid, anthropometry in ing.anthropometry.items():
        assert anthropometry.zero_posture_m is not None
        zero = np.asarray(anthropometry.zero_posture_m)
        reaches = np.concatenate([t.landmarks_m for t in ing.trials if t.subject_id == sid])
        median = float(np.nanmedian(np.linalg.norm(reaches[:, hnj] - reaches[:, t1], axis=1)))
        calibrated = float(np.linalg.norm(zero[hnj] - zero[t1]))
        assert abs(calibrated - median) < 1e-4, (sid, calibrated, median)
    held = _scores(root, **pig)
    assert not len(held["problems"])
    # Measured: 1.10 with the neck's length alone; 0.47 with the head's turn (head_pivot.py).
    assert held["residual_mm"] <= 1.48, held["residual_mm"]
    for name in ARM_AND_TRUNK + SHOULDER:  # the zero is the lab's: raw errors, the issue's
        limit = 4.0 if name in ("neck_vertical", "upperarm_axial_rotation") else 2.5
        assert held["raw"][name] <= limit, (name, held["raw"])  # measured: 0.2-1.8, neck 2.5


def test_segment_poses_with_a_held_static_calibrate(tmp_path_factory: pytest.TempPathFactory,
                                                   ) -> None:  # fmt: skip
    """c3d-segments (segment poses from a C3D's ROTATION group) with a static held seated: its
    landmarks are in the segments' own frames, so nothing is turned again. A slip on the way
    to the markers' offsets (05444ec) stopped such a run with an AttributeError."""
    segments = {"format": "c3d-segments"}
    held = _scores(_write(tmp_path_factory, "seated", **segments), **segments)
    assert not len(held["problems"])
    assert held["residual_mm"] <= 1.5, held["residual_mm"]  # measured: 0.82 (zero static 1.07)
    assert held["shoulder_deg"] <= 1.0, held["shoulder_deg"]  # measured: 0.80


def test_a_held_static_not_declared_held_is_named(upright: Path, seated: Path,
                                                 tmp_path: Path) -> None:  # fmt: skip
    """A static held seated with trials.csv's posture left empty is taken as the zero posture,
    as the contract says; calibration.csv's warning now says the upper arm is far from
    hanging and how to declare it. Departing subjects' own zero postures turn it 7.6 degrees
    at most (the built-in data, optical and tracker sets alike); this seated one 18 and 27."""
    root = tmp_path / "undeclared"
    shutil.copytree(seated, root)
    trials = pd.read_csv(root / "trials.csv", dtype=str, keep_default_na=False)
    trials["posture"] = ""
    trials.to_csv(root / "trials.csv", index=False)
    cal = ingest(root).calibration
    said = cal[cal.landmark == "EJC"].warning
    assert said.str.contains(r"the static trial holds the upper arm \d+ degrees from the zero "
                             r"posture's \(upright, arm hanging\): if it is held in another "
                             r"posture, say posture = held on its row of trials.csv").all(), said
    assert not ingest(upright).calibration.warning.str.contains("zero posture's").any()


def test_the_held_solves_jacobian_is_its_residuals_derivative() -> None:
    """The held posture's least squares is given its Jacobian (a point's column for joint j,
    ``a_j x (p - o_j)``): against central differences of the residual, on a linkage whose axes
    depart from the template's by ~10 degrees, postures away from zero, a landmark not seen
    (its children fitted where they sit) and the elbow's axis. Old main's numerical Jacobian
    took four residuals per step: 4.8 s to ingest two Plug-in Gait subjects held seated."""
    from dataclasses import replace

    from mocapik.anthropometry import from_stature
    from mocapik.ingest.held_posture import SEGMENT_GROUPS, _references, _SegmentFit
    from mocapik.joints import LANDMARKS
    from mocapik.linkage import build_linkage, forward_kinematics

    rng = np.random.default_rng(1)
    template = build_linkage(from_stature(1.7))
    axes = template.joint_axis + rng.normal(scale=0.2, size=template.joint_axis.shape)
    linkage = replace(template, joint_axis=axes / np.linalg.norm(axes, axis=1, keepdims=True))
    every = ((0, 5, 6, 7, 8, 9, 11), ("T1", "SC", "EJC", "WJC", "HNJ", "EYE", "TRL"))
    for trial in range(6):
        q = rng.normal(scale=0.5, size=14)
        held, _ = forward_kinematics(linkage, q + rng.normal(scale=0.1, size=14))
        if trial % 2:
            held[LANDMARKS.index("GH")] = np.nan
        for joints, names in (*SEGMENT_GROUPS, every):
            free = list(joints)
            seen = [i for i in map(LANDMARKS.index, names) if np.isfinite(held[i]).all()]
            ref, has_ref = _references(held, seen)
            axis = rng.normal(size=3)
            fit = _SegmentFit(linkage, q.copy(), free, seen, ref, has_ref,
                              axis / np.linalg.norm(axis) if 8 in free else None,
                              held[seen] - np.where(has_ref, held[ref], 0.0))  # fmt: skip
            x = q[free] + rng.normal(scale=0.3, size=len(free))
            numeric = np.stack([(fit.residual(x + h) - fit.residual(x - h)) / 2e-6
                                for h in 1e-6 * np.eye(len(free))], axis=1)  # fmt: skip
            np.testing.assert_allclose(fit.jacobian(x), numeric, atol=1e-8)


def test_a_parents_departure_does_not_bend_the_held_arm() -> None:
    """The held posture from a subject whose GH sits 6 cm from where the template's clavicle
    puts it: the arm's angles come from its own landmarks' vectors, not from the template's
    GH. Before, the elbow held at 75 degrees was solved at 67, the shoulder's abduction 8.7
    degrees off and its flexion 3.6."""
    from mocapik.anthropometry import from_stature, from_zero_posture
    from mocapik.ingest.held_posture import solve_held_posture
    from mocapik.joints import LANDMARKS
    from mocapik.linkage import build_linkage, forward_kinematics, zero_posture

    template = build_linkage(from_stature(1.75))
    zero = zero_posture(template)
    arm = [LANDMARKS.index(n) for n in ("GH", "EJC", "WJC", "FT")]
    zero[arm] += np.array([0.03, 0.05, -0.02])  # the whole arm hangs from a GH that departs
    subject = build_linkage(from_zero_posture(1.75, zero))
    q_true = np.radians([-12, 0, 0, 0, 0, 30, 8, 0, 75, -8, 0, -15, 0, 0.0])
    held, _ = forward_kinematics(subject, q_true)
    q = solve_held_posture(template, held)
    for name in ("shoulder_flexion", "shoulder_abduction", "elbow_flexion"):
        j = JOINT_NAMES.index(name)
        assert abs(np.degrees(q[j] - q_true[j])) < 0.5, (name, np.degrees(q - q_true))


def test_a_declared_elbow_is_held_at_its_value(seated: Path, tmp_path: Path) -> None:
    from mocapik.ingest.calibration import ELBOW

    root = _declare(seated, tmp_path / "elbow", ("elbow_flexion",))
    res = ingest(root)
    notes = set(res.calibration.static_posture)
    assert notes == {"held: elbow_flexion declared, the others solved segment by segment "
                     "against the template's directions, the upper arm's axial rotation by the "
                     "elbow's axis in the reaches (their zero is the template's)"}
    for a in res.anthropometry.values():
        assert a.static_q_rad is not None
        assert a.static_q_rad[ELBOW] == pytest.approx(np.radians(75.0), abs=1e-12)


def test_a_posture_that_is_not_one_is_refused_by_row(seated: Path, tmp_path: Path) -> None:
    root = tmp_path / "bad"
    shutil.copytree(seated, root)
    trials = pd.read_csv(root / "trials.csv", dtype=str, keep_default_na=False)
    trials.loc[(trials.kind == "static") & (trials.subject_id == "S01"), "posture"] = "sitting"
    trials.loc[0, "posture"] = "held"  # a reach holds nothing
    trials.to_csv(root / "trials.csv", index=False)
    q = quarantine_checked(root)
    reasons = " | ".join(q.reason)
    assert "posture must be zero or held (or empty for zero), got 'sitting'" in reasons
    assert "posture is for a static trial (kind = static): what it held" in reasons


def test_the_elbows_axis_is_found_from_a_hinges_turns() -> None:
    """The functional axis: a hinge's sensors give its axis to within noise, signed so that
    turning about it bends the elbow as the landmarks show; sensors that turn about every
    axis, a hinge that barely turns, or turns the landmarks' bend does not follow, give none."""
    from scipy.spatial.transform import Rotation

    from mocapik.ingest.held_posture import hinge_axis

    rng = np.random.default_rng(3)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    upper = Rotation.random(400, random_state=4).as_matrix()  # the upper arm anywhere
    mount = Rotation.random(random_state=5).as_matrix()
    flexion = rng.uniform(0.2, 2.2, 400)
    bend = flexion + rng.normal(0, np.radians(1.0), 400)  # the landmarks' view of it
    noise = Rotation.from_rotvec(rng.normal(0, np.radians(0.3), (400, 3))).as_matrix()
    for sign in (1.0, -1.0):  # the hinge's axis either way round in the sensor's frame
        turn = Rotation.from_rotvec(flexion[:, None] * sign * axis).as_matrix()
        found = hinge_axis(upper, upper @ turn @ mount @ noise, bend)
        assert found is not None
        assert np.degrees(np.arccos(min(1.0, float(found @ (sign * axis))))) < 1.0, sign
    fore = upper @ Rotation.from_rotvec(flexion[:, None] * axis).as_matrix() @ mount @ noise
    assert hinge_axis(upper, Rotation.random(400, random_state=6).as_matrix(), bend) is None
    still = upper @ Rotation.from_rotvec(0.05 * flexion[:, None] * axis).as_matrix() @ mount
    assert hinge_axis(upper, still, bend) is None
    assert hinge_axis(upper, fore, rng.permutation(bend)) is None  # the bend is not its turns


def test_the_acromion_distance_is_taken_back_to_zero_with_the_arm() -> None:
    """Plug-in Gait's GH is 0.17 of LSHO-RSHO below RSHO, which the upper arm's cluster
    carries: abducted 90 degrees, RSHO turns in toward the neck about GH and LSHO-RSHO is 15 %
    shorter, so GH was placed 1 cm too high; a T-pose fitted at 2.49 mm median residual
    against 0.98 with a zero-posture static (seed 20), now 1.17."""
    from mocapik.ingest.held_posture import acromions_at_zero_m
    from mocapik.linkage import axis_rotation

    fraction, width = 0.17, 0.36
    gh = np.array([0.02, -0.18, 0.55])
    rsho_zero = gh + np.array([0.0, 0.0, fraction * width])
    lsho = rsho_zero + np.array([0.0, width, 0.0])
    for abduction_deg in (90.0, 30.0, 0.0):
        arm = axis_rotation(np.array([1.0, 0.0, 0.0]), np.radians(-abduction_deg))
        held = lsho - (gh + arm @ (rsho_zero - gh))
        assert acromions_at_zero_m(held, fraction, arm) == pytest.approx(width, abs=1e-8)
        if abduction_deg == 90.0:
            assert np.linalg.norm(held) < 0.86 * width  # what the static shows: 0.305 m
    assert np.linalg.norm(held) == pytest.approx(width)  # at zero nothing to take back
