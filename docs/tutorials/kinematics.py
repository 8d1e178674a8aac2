""".. include:: ../kinematics.md"""
