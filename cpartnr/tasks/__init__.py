"""Tasks: the episode model, PARTNR evaluation, the generator and dataset tools."""
