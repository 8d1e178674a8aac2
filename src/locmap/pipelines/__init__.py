"""locmap.pipelines."""
