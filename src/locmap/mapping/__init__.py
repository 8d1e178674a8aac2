"""Maps built from scans: the voxel-hash local point-cloud map."""

from .voxel_map import VoxelHashMap

__all__ = ["VoxelHashMap"]
