"""Data: Recordings and Trajectories, file formats, dataset loaders and the simulator."""

from . import sim
from .datasets import info, list_datasets, load_graph, load_recording, resolve
from .disk import read_recording, write_recording
from .formats.kitti import read_kitti, write_kitti
from .formats.posegraph import PoseGraph, read_graph, write_graph
from .formats.tum import read_tum, write_tum
from .recording import LandmarkMap, Recording, Stream
from .trajectory import Trajectory, associate

__all__ = [
    "LandmarkMap",
    "PoseGraph",
    "Recording",
    "Stream",
    "Trajectory",
    "associate",
    "info",
    "list_datasets",
    "load_graph",
    "load_recording",
    "read_graph",
    "read_kitti",
    "read_recording",
    "read_tum",
    "resolve",
    "sim",
    "write_graph",
    "write_kitti",
    "write_recording",
    "write_tum",
]
