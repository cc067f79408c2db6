"""Runs: one episode end to end, sweeps over episodes x conditions x agents, run directories."""
