"""The onboard runtime: the six nodes of table 6.1 over a typed bus, on one injected clock."""
