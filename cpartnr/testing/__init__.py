"""Conformance checks for new agent kinds and tasks (like Gymnasium's ``check_env``)."""
