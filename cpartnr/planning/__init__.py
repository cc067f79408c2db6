"""The oracle: episodes compiled to PDDL, solved by Fast Downward, scheduled for two agents."""
