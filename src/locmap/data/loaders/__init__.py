"""Dataset loaders: real dataset folders into Recordings."""

__all__: list[str] = []
