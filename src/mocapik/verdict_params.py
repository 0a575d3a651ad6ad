"""The verdict rule's parameters (``[verdict]``), apart from the rule: reading them is light."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class VerdictParams:
    """The rule's parameters (``[verdict]`` in the pipeline parameters; docs/verdict.md).

    Attributes:
        alpha: the tests' level (the model comparison two-sided, each path bound one-sided).
        margin: how much better than the joint-space baseline a model's paths must be, as a
            fraction of the baseline's score, to explain them.
    """

    alpha: float = 0.05
    margin: float = 0.10
