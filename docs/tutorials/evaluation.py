""".. include:: ../evaluation.md"""
