"""Field work (pure): field boundaries, coverage planning (headlands, rows, turns) and coverage
accounting. File reading, pictures and the simulator glue live in altar.fieldwork (the shell)."""
