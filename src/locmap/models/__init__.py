"""locmap.models."""
