"""File formats read into and written from plain containers of arrays."""

__all__: list[str] = []
