"""Dataset loaders: real dataset folders into Recordings."""
