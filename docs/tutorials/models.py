""".. include:: ../models.md"""
