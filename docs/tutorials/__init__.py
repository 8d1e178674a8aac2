""".. include:: ../index.md"""
