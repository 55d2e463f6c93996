"""Field work, the shell side: field files from disk, route files, pictures, simulator glue."""
