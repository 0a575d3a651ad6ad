"""Statistics: repeated-measures ANOVA with sphericity corrections."""

from mocapik.stats.anova import Effect, orthonormal_contrasts, rm_anova

__all__ = ["Effect", "orthonormal_contrasts", "rm_anova"]
