"""File formats read into and written from plain containers of arrays."""
