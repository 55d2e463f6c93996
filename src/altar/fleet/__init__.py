"""The fleet: one supervisor, a team of robots on one field (docs/fleet.md)."""
