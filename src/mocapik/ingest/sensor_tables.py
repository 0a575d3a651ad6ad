"""The tables of the 6-DOF tracker kinds: [birds], [landmark_tracks] and landmarks.csv.

The per-subject kinds (markers, segment poses) define their birds and landmarks in their own
table; these serve the kinds whose sensors are strapped to segments.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from mocapik.body import LANDMARK_SEGMENTS, SEGMENTS
from mocapik.ingest.kinds import KINDS
from mocapik.ingest.problems import Problem
from mocapik.ingest.spec import DatasetSpec
from mocapik.ingest.table_fields import need_key, numbers_in
from mocapik.joints import LANDMARKS

if TYPE_CHECKING:  # pandas loads when a table is read, not with dataset.toml
    import pandas as pd


def birds_table(doc: dict[str, Any], fatal: list[Problem]) -> dict[int, str]:
    """[birds]: bird number -> the segment it is strapped to."""
    table = need_key(doc, "birds", dict, "", fatal) or {}
    birds: dict[int, str] = {}
    for key, segment in table.items():
        if not str(key).isdigit():
            fatal.append(Problem("dataset.toml", f"[birds] key {key!r} is not a bird number",
                                 fatal=True))  # fmt: skip
        elif segment not in SEGMENTS:
            fatal.append(Problem("dataset.toml", f"[birds].{key} = {segment!r} is not a segment; "
                                 f"expected one of {', '.join(SEGMENTS)}", fatal=True))  # fmt: skip
        elif segment in birds.values():
            first = next(k for k, s in birds.items() if s == segment)
            fatal.append(Problem("dataset.toml", f"[birds]: {segment} is given to birds {first} "
                                 f"and {key}; a segment carries one bird (which of them is on "
                                 f"the {segment}?)", fatal=True))  # fmt: skip
        else:
            birds[int(key)] = str(segment)
    if "birds" in doc and not table:
        fatal.append(Problem("dataset.toml", "[birds] is empty: name the segment each bird is "
                             "strapped to, e.g. 1 = \"torso\"", fatal=True))  # fmt: skip
    return birds


def landmark_tracks(doc: dict[str, Any], birds: dict[int, str], kind: str,
                     fatal: list[Problem]) -> dict[int, str]:  # fmt: skip
    """[landmark_tracks]: position-only sensors, each the path of one landmark."""
    table = doc.get("landmark_tracks")
    if table is None:
        return {}
    if kind in KINDS and KINDS[kind].per_subject:
        fatal.append(Problem("dataset.toml", f"[landmark_tracks] is for tracker logs; with kind "
                             f"{kind!r} a landmark is defined in [{KINDS[kind].table}]",
                             fatal=True))  # fmt: skip
        return {}
    if not isinstance(table, dict) or not table:
        fatal.append(Problem("dataset.toml", "[landmark_tracks] must be a table of sensor "
                             "number = landmark, e.g. 6 = \"FT\"", fatal=True))  # fmt: skip
        return {}
    tracks: dict[int, str] = {}
    for key, name in table.items():
        where = f"[landmark_tracks].{key}"
        if not str(key).isdigit():
            fatal.append(Problem("dataset.toml", f"{where}: {key!r} is not a sensor number",
                                 fatal=True))  # fmt: skip
        elif name not in LANDMARKS or name == "HPT":
            fatal.append(Problem("dataset.toml", f"{where} = {name!r} is not a landmark a sensor "
                                 f"can track; expected one of "
                                 f"{', '.join(n for n in LANDMARKS if n != 'HPT')}",
                                 fatal=True))  # fmt: skip
        elif int(key) in birds:
            fatal.append(Problem("dataset.toml", f"{where}: sensor {key} is a bird in [birds] "
                                 "too; a sensor is a bird (6 DOF, on a segment) or a landmark "
                                 "track (its position only), not both", fatal=True))  # fmt: skip
        elif name in tracks.values():
            fatal.append(Problem("dataset.toml", f"{where}: {name} is tracked by two sensors",
                                 fatal=True))  # fmt: skip
        else:
            tracks[int(key)] = str(name)
    return tracks


def check_landmarks(spec: DatasetSpec, subjects: pd.DataFrame, landmarks: pd.DataFrame,
                    problems: list[Problem]) -> set[str]:  # fmt: skip
    """landmarks.csv checked against [birds]: the subjects whose landmarks cannot be used."""
    import pandas as pd

    bad: set[str] = set()
    seat_hpt = (landmarks["landmark"].astype(str).eq("HPT")
                & landmarks["bird"].astype(str).str.strip().eq(""))  # fmt: skip
    for axis in "xyz":  # the seat gives HPT: its numbers, if any, are not used
        landmarks.loc[seat_hpt, axis] = "0"
    wrong = numbers_in(landmarks, "landmarks.csv", ("x", "y", "z"), problems)
    bad |= set(landmarks["subject_id"][wrong])
    bird_text = landmarks["bird"].astype(str).str.strip()
    bird = pd.to_numeric(bird_text, errors="coerce")
    bird[(bird % 1 != 0) | ~np.isfinite(bird)] = np.nan  # 1.5 or inf is no bird number
    for i in np.flatnonzero(bird.isna().to_numpy() & bird_text.ne("").to_numpy()):
        sid = str(landmarks["subject_id"].iloc[i])
        problems.append(Problem("landmarks.csv", f"bird must be a bird number or empty, got "
                                f"{bird_text.iloc[i]!r}", row=int(i) + 2, column="bird",
                                subject_id=sid))  # fmt: skip
        bad.add(sid)
    landmarks["bird"] = bird.astype("Int64")
    m = spec.metres_per_unit
    for axis in "xyz":
        landmarks[f"{axis}_m"] = landmarks[axis] * m
    for k, row in enumerate(landmarks.itertuples(index=False)):
        line = k + 2
        sid, name, b = str(row.subject_id), str(row.landmark), row.bird
        if name not in LANDMARK_SEGMENTS:
            problems.append(Problem("landmarks.csv", f"unknown landmark {name!r}; expected one of "
                                    f"{', '.join(LANDMARKS)}", row=line, column="landmark",
                                    subject_id=sid))  # fmt: skip
            continue
        if pd.isna(b):
            if name != "HPT":
                problems.append(Problem("landmarks.csv", f"{name} has no bird (only HPT may be "
                                        "given by the seat)", row=line, column="bird",
                                        subject_id=sid))  # fmt: skip
                bad.add(sid)
            continue
        if int(b) not in spec.birds:
            problems.append(Problem("landmarks.csv", f"bird {int(b)} is not in dataset.toml "
                                    f"[birds] ({', '.join(map(str, spec.birds))})", row=line,
                                    column="bird", subject_id=sid))  # fmt: skip
            bad.add(sid)
        elif spec.birds[int(b)] not in LANDMARK_SEGMENTS[name]:
            problems.append(Problem("landmarks.csv", f"{name} is digitised on bird {int(b)} "
                                    f"({spec.birds[int(b)]}); expected a bird on "
                                    f"{' or '.join(LANDMARK_SEGMENTS[name])}", row=line,
                                    column="bird", subject_id=sid))  # fmt: skip
            bad.add(sid)
        elif np.isfinite(row.x_m) and np.linalg.norm([row.x_m, row.y_m, row.z_m]) > 0.6:
            problems.append(Problem("landmarks.csv", f"{name} lies {np.linalg.norm([row.x_m, row.y_m, row.z_m]):.2f} m "  # noqa: E501
                                    f"from its bird: more than a segment's length (0.6 m); is "
                                    f"[units].length = {spec.length_unit!r} right?", row=line,
                                    subject_id=sid))  # fmt: skip
            bad.add(sid)
    strangers = sorted(set(landmarks["subject_id"].astype(str))
                       - set(subjects["subject_id"].astype(str)))  # fmt: skip
    for sid in subjects["subject_id"]:
        found = _subject_rows_problems(spec, str(sid), landmarks, strangers)
        problems += found
        if found:
            bad.add(str(sid))
    return bad


def _subject_rows_problems(spec: DatasetSpec, sid: str, landmarks: pd.DataFrame,
                           strangers: list[str]) -> list[Problem]:  # fmt: skip
    """What one subject's rows of landmarks.csv lack or repeat.

    ``strangers``: the ids the table has that subjects.csv does not list (a misspelt id).
    """
    mine = landmarks[landmarks["subject_id"] == sid]
    if mine.empty:
        hint = (f" (landmarks.csv has rows for {', '.join(strangers)}, which subjects.csv does "
                "not list: a misspelt subject_id?)" if strangers else "")  # fmt: skip
        return [Problem("landmarks.csv", f"subject {sid} has no rows; its trials are set aside"
                        f"{hint}", subject_id=sid)]  # fmt: skip
    found = []
    for name in sorted(set(mine["landmark"][mine["landmark"].duplicated()])):
        rows = (landmarks["subject_id"] == sid) & (landmarks["landmark"] == name)
        lines = ", ".join(str(int(i) + 2) for i in np.flatnonzero(rows.to_numpy()))
        found.append(Problem("landmarks.csv", f"landmark {name} of subject {sid} is given more "
                             f"than once (lines {lines}): keep one", subject_id=sid))  # fmt: skip
    # Without a head sensor the head's landmarks cannot move with it: not needed.
    optional = {"HPT"} | set(spec.tracks.values()) | (
        set() if "head" in spec.birds.values() else set(HEAD_LANDMARKS))  # fmt: skip
    missing = [n for n in LANDMARKS if n not in optional and n not in set(mine["landmark"])]
    if missing:
        found.append(Problem("landmarks.csv", f"subject {sid} has no {', '.join(missing)}; its "
                             "trials are set aside", subject_id=sid))  # fmt: skip
    return found


HEAD_LANDMARKS = ("HNJ", "EYE", "TRL", "TRR")


LANDMARK_COLUMNS = ("subject_id", "landmark", "bird", "x", "y", "z")
