"""Mission clients: programs that speak the MCC protocol to robots (the acceptance harness)."""
