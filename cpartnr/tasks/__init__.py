"""Tasks: the episode model, PARTNR evaluation, the generator and dataset tools."""

from cpartnr.tasks.unroll import EvaluationRules

__all__ = ["EvaluationRules"]
