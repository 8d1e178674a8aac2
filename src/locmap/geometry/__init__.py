"""locmap.geometry."""
