"""`mocapik synth`: a synthetic dataset directory (data_schema/contract.json) with its truth.

:func:`generate` is pure (arrays and tables in, a :class:`SyntheticDataset` out);
:func:`write_dataset` is the I/O shell, writing into a temporary folder renamed at the end.
Same seed and options, same bytes.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from mocapik import __version__
from mocapik.ingest.spec import METRES_PER_UNIT
from mocapik.joints import JOINT_NAMES
from mocapik.synth import artifacts as art
from mocapik.synth import motion, population, sensors
from mocapik.synth.options import (
    STATIC_POSTURES_DEG,
    SynthError,
    SynthOptions,
)
from mocapik.synth.rows import rows_text
from mocapik.urdf import to_urdf

FloatArray = NDArray[np.float64]

POSITION_DECIMALS = {"in": 5, "cm": 4, "mm": 3, "m": 6}


@dataclass(frozen=True, eq=False)
class SyntheticDataset:
    """Everything a dataset directory holds, in memory (SI units)."""

    options: SynthOptions
    subjects: list[population.Subject]
    specs: list[motion.TrialSpec]
    truth: motion.TrueMotion
    mountings: dict[str, sensors.Mounting]
    landmarks: dict[str, list[tuple[str, int | None, FloatArray]]]
    artifacts: list[art.Artifact] = field(default_factory=list)


def generate(options: SynthOptions) -> SyntheticDataset:
    """Subjects, schedule, true motion, bird mountings and the artifact plan (no raw rows yet)."""
    rng = np.random.default_rng(options.seed)
    coordinated = options.truth == "coordinated"
    if options.exact and options.noise:
        options = dataclasses.replace(options, noise=False)
    subjects = population.draw_subjects(options.subjects, rng, coordinated=coordinated,
                                        exact=options.exact,
                                        geometry=options.geometry,
                                        variability=options.variability_scale)  # fmt: skip
    specs = motion.schedule(subjects, options.repetitions, rng)
    truth = motion.generate_motion(subjects, specs, rng, coordinated=coordinated,
                                   exact=options.exact,
                                   joint_space=options.truth == "joint-space")  # fmt: skip
    realistic = options.artifacts == "realistic"
    mountings = {
        s.subject_id: sensors.draw_mounting(s.linkage, rng, backward_torso=realistic,
                                            square=options.square_sensors)
        for s in subjects
    }
    landmarks = {
        s.subject_id: sensors.landmark_table(
            s.linkage, mountings[s.subject_id], rng,
            options.digitising_sd_m,
        )
        for s in subjects
    }
    planned: list[art.Artifact] = []
    if realistic:
        planned = art.plan_artifacts(
            [(sp.subject_id, sp.trial_id, float(truth.onset_s[i]), float(truth.offset_s[i]))
             for i, sp in enumerate(specs)],
            rng,
        )  # fmt: skip
    return SyntheticDataset(options, subjects, specs, truth, mountings, landmarks, planned)


def raw_csv(ds: SyntheticDataset, index: int, rng: np.random.Generator) -> str:
    """The raw file of trial ``index`` as text (units of the dataset)."""
    spec = ds.specs[index]
    subject = next(s for s in ds.subjects if s.subject_id == spec.subject_id)
    n = int(ds.truth.n_samples[index])
    rows = sensors.records(
        subject.linkage,
        ds.mountings[spec.subject_id],
        ds.truth.time_s[:n],
        ds.truth.q_rad[index, :n],
        rng,
        noise=ds.options.noise_level,
    )
    if ds.options.artifacts == "realistic":
        mine = [
            a
            for a in ds.artifacts
            if (a.subject_id, a.trial_id) == (spec.subject_id, spec.trial_id)
        ]
        rows = art.apply_artifacts(rows, mine, rng, jitter=True)
    return _records_csv(ds, rows)


STATIC_TRIAL_ID = "static"
STATIC_S = 2.0  # how long a static trial holds its posture [s]


def static_q_rad(posture: str) -> FloatArray:
    """The posture (14,) [rad] a synthetic static trial holds (:data:`STATIC_POSTURES_DEG`)."""
    q = np.zeros(len(JOINT_NAMES))
    for name, deg in STATIC_POSTURES_DEG[posture].items():
        q[JOINT_NAMES.index(name)] = np.radians(deg)
    return q


def static_csv(ds: SyntheticDataset, subject: population.Subject,
               rng: np.random.Generator) -> str:  # fmt: skip
    """The raw file of a subject's static trial: its posture held for :data:`STATIC_S`."""
    time_s = np.arange(round(STATIC_S * motion.RATE_HZ)) / motion.RATE_HZ
    held = static_q_rad(ds.options.static_posture)
    rows = sensors.records(subject.linkage, ds.mountings[subject.subject_id], time_s,
                           np.repeat(held[None], len(time_s), axis=0), rng,
                           noise=ds.options.noise_level)  # fmt: skip
    return _records_csv(ds, rows)


def _records_csv(ds: SyntheticDataset, rows: FloatArray) -> str:
    """Raw rows (:func:`sensors.records`) as the text of a raw file (units of the dataset)."""
    unit = METRES_PER_UNIT[ds.options.length_unit]
    dec = f"%.{POSITION_DECIMALS[ds.options.length_unit]}f"
    values = np.column_stack([rows[:, :2], rows[:, 2:5] / unit, np.rad2deg(rows[:, 5:8])])
    formats = ("%.4f", "%d", dec, dec, dec, "%.3f", "%.3f", "%.3f")
    return "time_s,bird,x,y,z,azimuth,elevation,roll\n" + rows_text(values, formats)


def _dataset_toml(ds: SyntheticDataset) -> str:
    unit = METRES_PER_UNIT[ds.options.length_unit]
    t = ", ".join(repr(round(float(v) / unit, 6)) for v in sensors.TRANSMITTER_POS_IN_L_M)
    rot = ", ".join(
        "[" + ", ".join(repr(float(v)) for v in row) + "]" for row in sensors.TRANSMITTER_ROT_TO_L
    )
    birds = "\n".join(f'{b} = "{seg}"' for b, seg in sensors.BIRDS.items())
    return (
        f'name = "synthetic-{ds.options.truth}-seed{ds.options.seed}"\n'
        "format_version = 1\n\n[units]\n"
        f'length = "{ds.options.length_unit}"\nangle = "deg"\n\n'
        '[tracker]\nkind = "flock-of-birds"\nsampling_hz = 100.0\neuler = "zyx"\n\n'
        f"[transmitter]\nrotation = [{rot}]\ntranslation = [{t}]\n\n"
        f"[birds]\n{birds}\n\n[seat]\nhip_point = [0.0, 0.0, 0.0]\n"
    )


def _generator_toml(ds: SyntheticDataset) -> str:
    o = ds.options
    alpha_sd = population.ALPHA_SD * o.variability_scale if o.truth == "coordinated" else 0.0
    lines = [
        "# Every parameter that generated this dataset (mocapik synth). Lengths m, angles rad.",
        f'mocapik_version = "{__version__}"',
        f"seed = {o.seed}",
        f"subjects = {o.subjects}",
        f"repetitions = {o.repetitions}",
        f'truth = "{o.truth}"',
        f'artifacts = "{o.artifacts}"',
        f'length_unit = "{o.length_unit}"',
        f'format = "{o.format}"',
        f"noise = {str(o.noise).lower()}",
        f"digitising = {str(o.digitising_sd_m > 0.0).lower()}",
        f"exact = {str(o.exact).lower()}",
        f'geometry = "{o.geometry}"',
        f"static = {str(o.static).lower()}",
        f"static_s = {STATIC_S if o.static else 0.0}",
        f'static_posture = "{o.static_posture}"',
        f"static_q_deg = {np.round(np.degrees(static_q_rad(o.static_posture)), 6).tolist()}",
        "",
        "[motion]",
        f"rate_hz = {motion.RATE_HZ}",
        f"rest_pre_s = {motion.REST_PRE_S}",
        f"rest_post_s = {motion.REST_POST_S}",
        f"speed_shape_beta = {list(motion.SPEED_SHAPE)}",
        f"bow_m = {list(motion.BOW_M)}",
        f"head_lead_s = {list(motion.LEAD_S)}",
        f"head_duration_fraction = {list(motion.HEAD_FRACTION)}",
        'movement_time_s = "0.8 + 0.7 * clip((travel_m - 0.35) / 0.6, 0, 1) + N(0, 0.04)"',
        "",
        "[weights]",
        f"joints = {list(JOINT_NAMES)}",
        f"log_mean = {[round(float(v), 6) for v in population.LOG_WEIGHT_MEAN]}",
        f"log_low_target = {population.LOG_WEIGHT_LOW.tolist()}",
        f"log_per_eccentricity = {population.LOG_WEIGHT_ECC.tolist()}",
        f"log_subject_sd = {population.LOG_WEIGHT_SUBJECT_SD * o.variability_scale}",
        f"log_trial_sd = {population.LOG_WEIGHT_TRIAL_SD * o.variability_scale}",
        f"alpha_mean = {population.ALPHA_MEAN if o.truth == 'coordinated' else 0.0}",
        f"alpha_sd = {alpha_sd}",
        "",
        "[sensors]",
        f"position_noise_rms_m = {sensors.POSITION_NOISE_RMS_M * o.noise_level}",
        f"orientation_noise_rms_deg = {sensors.ORIENTATION_NOISE_RMS_DEG * o.noise_level}",
        f"digitising_sd_m = {o.digitising_sd_m}",
        f"bird_delay_s = {sensors.BIRD_DELAY_S}",
        f"skin_motion_m_per_rad = {o.skin_motion_m_per_rad!r}  # c3d-markers' soft tissue",
        f"occlusion = {o.occlusion!r}  # c3d-markers' samples missing at random",
        f"occlusion_run_s = {o.occlusion_run_s!r}  # their mean run of misses (0: independent)",
        f"square_sensors = {str(o.square_sensors).lower()}  # birds square at the zero posture",
        f'marker_set = "{o.marker_set}"  # c3d-markers: clusters, or Plug-in Gait\'s markers',
    ]
    for s in ds.subjects:
        lines += [
            "",
            "[[subject]]",
            f'subject_id = "{s.subject_id}"',
            f"alpha = {s.alpha!r}",
            f"stature_m = {s.anthropometry.stature_m!r}",
            f"log_weight_offset = {[round(float(v), 9) for v in s.log_weight_offset]}",
            f"start_q_rad = {[round(float(v), 9) for v in s.start_q_rad]}",
        ]
    for a in ds.artifacts:
        lines += [
            "",
            "[[artifact]]",
            f'kind = "{a.kind}"',
            f'subject_id = "{a.subject_id}"',
            f'trial_id = "{a.trial_id}"',
            f"bird = {a.bird}",
            f"start_s = {a.start_s!r}",
            f"end_s = {a.end_s!r}",
        ]
    if o.artifacts == "realistic":
        lines += ["", "[[artifact]]", 'kind = "time_jitter"', 'subject_id = "*"',
                  'trial_id = "*"', "bird = 0", f"sd_s = {art.JITTER_SD_S}"]  # fmt: skip
        lines += ["", "[[artifact]]", 'kind = "angle_wrap"', 'subject_id = "*"',
                  'trial_id = "*"', "bird = 1"]  # fmt: skip
    return "\n".join(lines) + "\n"


def write_dataset(
    ds: SyntheticDataset,
    out: Path,
    *,
    progress: Callable[[int, int], None] | None = None,
) -> Path:
    """Write ``ds`` as a dataset directory at ``out`` (which must not exist or be empty)."""
    out = Path(out)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise SynthError(f"{out}: exists and is not an empty folder; choose a new path")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        _write_into(ds, tmp, progress)
        if ds.options.format != "flock-of-birds":
            from mocapik.synth.c3d_format import Occlusion, PlugInGait, SkinMotion
            from mocapik.synth.formats import convert_raw_files

            o = ds.options
            skin = SkinMotion(o.skin_motion_m_per_rad, o.seed) if o.skin_motion_m_per_rad else None
            hidden = Occlusion(o.occlusion, o.seed, o.occlusion_run_s) if o.occlusion else None
            pig = (None if o.marker_set == "clusters" else PlugInGait(
                o.marker_set == "plug-in-gait",
                sensors.POSITION_NOISE_RMS_M * o.noise_level / np.sqrt(3.0), o.seed))
            convert_raw_files(tmp, o.format, ds.mountings,
                              {s.subject_id: s.linkage for s in ds.subjects},
                              skin=skin, occlusion=hidden, plug_in_gait=pig)  # fmt: skip
        if out.exists():
            out.rmdir()
        os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out


def _with_static_trials(ds: SyntheticDataset, root: Path, table: pd.DataFrame) -> pd.DataFrame:
    """trials.csv's reach rows and one static row per subject; the static trials' files."""
    table = table.assign(kind="reach")
    # A static trial has no target: its target columns are empty.
    static = pd.DataFrame("", index=range(len(ds.subjects)), columns=table.columns)
    static["subject_id"] = [s.subject_id for s in ds.subjects]
    static["trial_id"] = STATIC_TRIAL_ID
    static["kind"] = "static"
    static["file"] = [f"raw/{s.subject_id}/{STATIC_TRIAL_ID}.csv" for s in ds.subjects]
    if ds.options.static_posture != "zero":  # the dataset says what the static holds
        table["posture"] = ""
        static["posture"] = "held"
    table = pd.concat([table.astype(object), static], ignore_index=True)
    static_seeds = np.random.SeedSequence([ds.options.seed, 2]).spawn(len(ds.subjects))
    for s, seed in zip(ds.subjects, static_seeds, strict=True):
        (root / "raw" / s.subject_id).mkdir(parents=True, exist_ok=True)
        (root / "raw" / s.subject_id / f"{STATIC_TRIAL_ID}.csv").write_text(
            static_csv(ds, s, np.random.default_rng(seed)), encoding="utf-8")
    return table


def _write_into(
    ds: SyntheticDataset, root: Path, progress: Callable[[int, int], None] | None
) -> None:
    unit = METRES_PER_UNIT[ds.options.length_unit]
    dec = POSITION_DECIMALS[ds.options.length_unit]
    (root / "truth").mkdir(parents=True)
    (root / "dataset.toml").write_text(_dataset_toml(ds), encoding="utf-8")
    pd.DataFrame(
        {
            "subject_id": [s.subject_id for s in ds.subjects],
            "sex": [s.sex for s in ds.subjects],
            "age_years": [s.age_years for s in ds.subjects],
            "stature_cm": [round(s.anthropometry.stature_m * 100, 1) for s in ds.subjects],
        }
    ).to_csv(root / "subjects.csv", index=False, lineterminator="\n")
    lm_rows = [
        (sid, name, "" if bird is None else bird, *np.round(xyz / unit, dec))
        for sid, table in ds.landmarks.items()
        for name, bird, xyz in table
    ]
    pd.DataFrame(lm_rows, columns=["subject_id", "landmark", "bird", "x", "y", "z"]).to_csv(
        root / "landmarks.csv", index=False, lineterminator="\n"
    )
    by_id = {s.subject_id: s for s in ds.subjects}
    trial_rows = []
    for i, sp in enumerate(ds.specs):
        tgt = ds.truth.target_m[i] / unit
        home = motion.home_target_in_L(by_id[sp.subject_id]) / unit
        trial_rows.append(
            (sp.subject_id, sp.trial_id, f"raw/{sp.subject_id}/{sp.trial_id}.csv", sp.azimuth_deg,
             sp.height, sp.distance_cm, *np.round(tgt, dec), sp.repetition, *np.round(home, dec))
        )  # fmt: skip
    columns = ["subject_id", "trial_id", "file", "target_azimuth_deg", "target_height",
               "target_distance_cm", "target_x", "target_y", "target_z", "repetition",
               "home_x", "home_y", "home_z"]  # fmt: skip
    table = pd.DataFrame(trial_rows, columns=columns)
    if ds.options.static:
        table = _with_static_trials(ds, root, table)
    table.to_csv(root / "trials.csv", index=False, lineterminator="\n")
    # One random stream per trial, derived from the seed: files do not depend on write order.
    seeds = np.random.SeedSequence([ds.options.seed, 1]).spawn(len(ds.specs))
    for i, sp in enumerate(ds.specs):
        folder = root / "raw" / sp.subject_id
        folder.mkdir(parents=True, exist_ok=True)
        text = raw_csv(ds, i, np.random.default_rng(seeds[i]))
        (folder / f"{sp.trial_id}.csv").write_text(text, encoding="utf-8")
        if progress is not None:
            progress(i + 1, len(ds.specs))
    frames = []
    for i, sp in enumerate(ds.specs):
        n = int(ds.truth.n_samples[i])
        frame = pd.DataFrame(ds.truth.q_rad[i, :n], columns=list(JOINT_NAMES))
        frame.insert(0, "time_s", ds.truth.time_s[:n])
        frame.insert(0, "trial_id", sp.trial_id)
        frame.insert(0, "subject_id", sp.subject_id)
        frames.append(frame)
    # Row groups of 100,000 rows: a reader can take the truth a part at a time.
    pd.concat(frames, ignore_index=True).to_parquet(
        root / "truth" / "joint_angles.parquet", index=False, row_group_size=100_000
    )
    pd.DataFrame(
        {
            "subject_id": [sp.subject_id for sp in ds.specs],
            "trial_id": [sp.trial_id for sp in ds.specs],
            "onset_s": ds.truth.onset_s,
            "offset_s": ds.truth.offset_s,
            "engine_flags": ds.truth.flags,
            "ft_error_end_m": ds.truth.ft_error_end_m,
        }
    ).to_csv(root / "truth" / "trials.csv", index=False, lineterminator="\n", float_format="%.9g")
    (root / "truth" / "generator.toml").write_text(_generator_toml(ds), encoding="utf-8")
    for s in ds.subjects:
        (root / "truth" / f"{s.subject_id}.urdf").write_text(
            to_urdf(s.linkage, robot_name=s.subject_id), encoding="utf-8"
        )
