"""locmap.estimation."""
