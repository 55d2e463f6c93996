"""The fleet in the simulator: team scenarios, the in-process team run and its figures."""
