"""The simulator: scenarios, the one world model, the in-process run, metrics and plots."""
