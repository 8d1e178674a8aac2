"""locmap.data."""
