"""locmap.evaluation."""
