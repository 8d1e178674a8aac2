""".. include:: ../filters.md"""
