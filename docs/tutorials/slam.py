""".. include:: ../slam.md"""
