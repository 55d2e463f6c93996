"""Mission control: the sans-IO session core both servers stand on (session.py), and mission
clients, programs that speak the MCC protocol to robots (the acceptance harness)."""
