""".. include:: ../positioning.md"""
