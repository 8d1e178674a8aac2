"""Maps built from scans: the voxel-hash local point-cloud map, log-odds occupancy grids (planar, with
their distance and likelihood fields) and the 3-D hashed-voxel occupancy map."""

from .._lazy import exports

__all__, __getattr__, __dir__ = exports(
    __name__,
    {
        "voxel_map": ("VoxelHashMap",),
        "occupancy": ("OccupancyGrid", "integrate_scans", "scan_endpoints"),
        "occupancy_fields": ("LikelihoodField", "distance_field"),
        "voxel_occupancy": ("VoxelOccupancy",),
    },
)
