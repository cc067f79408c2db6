"""Conformance checks for new agent kinds and tasks (like Gymnasium's ``check_env``)."""

from cpartnr.testing.checks import ConformanceError, check_agent, check_task

__all__ = ["ConformanceError", "check_agent", "check_task"]
