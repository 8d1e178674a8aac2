"""locmap.report."""
