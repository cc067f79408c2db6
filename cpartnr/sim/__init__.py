"""The SimPy engine: true state, timed skills, perception, the channel and the event log."""
