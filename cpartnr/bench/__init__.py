"""``cpartnr bench``: the performance benchmarks of targets.md."""
