"""Maps built from scans: the voxel-hash local point-cloud map and log-odds occupancy grids."""

from .._lazy import exports

__all__, __getattr__, __dir__ = exports(
    __name__,
    {
        "voxel_map": ("VoxelHashMap",),
        "occupancy": ("OccupancyGrid", "integrate_scans", "scan_endpoints"),
        "occupancy_fields": ("LikelihoodField", "distance_field"),
    },
)
