"""Data: Recordings and Trajectories, file formats, dataset loaders and the simulator."""

from .._lazy import exports

__all__, __getattr__, __dir__ = exports(
    __name__,
    {
        "sim": ("sim",),
        "datasets": ("info", "list_datasets", "load_graph", "load_recording", "resolve"),
        "disk": ("read_recording", "write_recording"),
        "formats.kitti": ("read_kitti", "write_kitti"),
        "formats.posegraph": ("PoseGraph", "read_graph", "write_graph"),
        "formats.tum": ("read_tum", "write_tum"),
        "recording": ("LandmarkMap", "Recording", "Stream"),
        "trajectory": ("Trajectory", "associate"),
    },
)
