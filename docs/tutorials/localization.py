""".. include:: ../localization.md"""
