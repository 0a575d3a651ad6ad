"""The report's opening: what the study found (``tables/verdict.csv``) and the rule that said it."""

from __future__ import annotations

import html

import pandas as pd

HEADLINES = {
    "coordinated": "The coordinated model explains these movements, and better than the "
                   "non-coordinated one.",
    "noncoordinated": "The non-coordinated models explain these movements, and better than the "
                      "coordinated one.",
    "neither": "Neither model explains these movements.",
    "undecided": "Undecided: this dataset cannot tell the models apart.",
}


def verdict_section(verdict: pd.DataFrame | None) -> str:
    """The verdict, its reason, the rule and the figures it used (empty without a verdict)."""
    if verdict is None or not len(verdict):
        return ""
    row = verdict.iloc[0]
    word = str(row["verdict"])
    reason = html.escape(_sentence(str(row["reason"])))
    parts = ["<h2>What the study found</h2>",
             f'<p class="banner"><b>Verdict: {html.escape(word)}.</b> '
             f"{html.escape(HEADLINES.get(word, ''))} {reason}.</p>"]
    margin = float(row["margin"])
    parts.append(
        '<p class="note"><b>The rule</b> (fixed in advance, the same for every dataset; '
        "docs/verdict.md). A trial's score is the mean over a set of joints of the RMS error of "
        "the time-normalised path. (1) A model <i>explains</i> the paths when its score on the "
        f"manual joints (q1-qm9) is below {1 - margin:.2f} times that of a minimum-jerk path in "
        "joint space from the same start to the model's own end posture (a baseline that is "
        "neither model and shares the model's end-posture error): the one-sided "
        f"{1 - float(row['alpha']):.0%} bound of the geometric mean ratio over subjects below "
        "it; it <i>fails</i> when the other bound is above it. (2) The models are compared on "
        "the torso (q1-q3, the joints both subsystems drive) by a paired t-test over subjects "
        f"(level {float(row['alpha']):g}). Verdict: the model significantly better, if it "
        "explains the paths; <i>neither</i> when the better one, or with no significant "
        "difference both, fail; <i>undecided</i> otherwise.</p>")  # fmt: skip
    shown = [c for c in ("n_subjects", "n_trials", "coordinated_rms_deg",
                         "noncoordinated_rms_deg", "coordinated_shared_rms_deg",
                         "noncoordinated_shared_rms_deg", "p_models", "coordinated_path_ratio",
                         "coordinated_path_ratio_low", "coordinated_path_ratio_high",
                         "coordinated_paths", "noncoordinated_path_ratio",
                         "noncoordinated_path_ratio_low", "noncoordinated_path_ratio_high",
                         "noncoordinated_paths") if c in verdict.columns]  # fmt: skip
    if shown:
        rows = "".join(f"<tr><td>{html.escape(c)}</td><td>{html.escape(_value(row[c]))}</td></tr>"
                       for c in shown)  # fmt: skip
        parts.append("<details><summary>The figures the rule used (tables/verdict.csv)"
                     "</summary><table><tr><th>figure</th><th>value</th></tr>"
                     f"{rows}</table></details>")
    return "".join(parts)


def _value(v: object) -> str:
    return f"{v:.3g}" if isinstance(v, float) else str(v)


def _sentence(text: str) -> str:
    return text[:1].upper() + text[1:]
