"""``locmap datasets fetch``: the shared datasets downloaded with pooch to a user cache, checked by SHA-256.

Each ``Source`` (one per folder of the data directory) names the dataset's ``home`` (where it is published and
described), its licence, and each file as we use it: its path in the data directory, its SHA-256 (computed
from the shared copy) and, where the file is published byte for byte under a URL of its own, that ``origin``
URL (unverified from here: these machines reach no other hosts; a wrong one fails its checksum).
Files go to ``cache_dir()`` (``LOCMAP_CACHE``, else the platform's user cache), never to ``LOCMAP_DATA``; a
download whose checksum differs is refused with an error naming the file and leaves nothing behind (pooch
writes to a temporary file and renames it only after the check). A ``mirror`` (``--mirror URL`` or
``LOCMAP_MIRROR``) serves every file at MIRROR/PATH, PATH its path in the data directory.
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass
from pathlib import Path

from ..errors import InputError, SettingsError
from .datasets import DATASETS

__all__ = ["Source", "cache_dir", "fetch", "files", "sources_of"]


def files(text: str) -> tuple[tuple[str, str, str | None], ...]:
    """Registry lines: a file's PATH, then indented its SHA-256 and, where it has one, its origin URL."""
    entries: list[list] = []
    for line in text.splitlines():
        value = line.strip()
        if not value:
            continue
        if not line.startswith(" "):
            entries.append([value, None, None])
        else:
            entries[-1][2 if value.startswith(("http://", "https://")) else 1] = value
    return tuple(map(tuple, entries))


@dataclass(frozen=True)
class Source:
    """A folder of datasets: ``home`` page, ``licence`` and ``files`` (path, sha256, origin URL or None)."""

    home: str
    licence: str
    files: tuple[tuple[str, str, str | None], ...]


def cache_dir() -> Path:
    """``LOCMAP_CACHE``, else the platform's user cache folder for locmap (pooch.os_cache)."""
    env = os.environ.get("LOCMAP_CACHE")
    if env:
        return Path(env).expanduser()
    import pooch

    return Path(pooch.os_cache("locmap"))


def sources_of(name: str) -> list[str]:
    """The ``SOURCES`` keys ``name`` means: ``all``, a source folder, or a registered dataset's folder."""
    if name == "all":
        return list(SOURCES)
    if name in SOURCES:
        return [name]
    if name in DATASETS:
        return [DATASETS[name].path.split("/")[0]]
    valid = ", ".join(["all", *SOURCES, *(n for n in DATASETS if DATASETS[n].path.split("/")[0] in SOURCES)])
    raise SettingsError(f"unknown dataset {name!r} to fetch; valid: {valid}")


def fetch(
    name: str, mirror: str | None = None, cache: Path | None = None, progress: bool = False
) -> list[Path]:
    """Download the files of ``name`` (``sources_of``) into ``cache`` (default ``cache_dir()``), each checked
    against its SHA-256; files there with the right checksum are kept. The paths, in registry order."""
    try:
        import pooch
    except ImportError:
        raise SettingsError('locmap datasets fetch needs pooch: pip install "locmap[fetch]"') from None
    mirror = mirror if mirror is not None else os.environ.get("LOCMAP_MIRROR")
    root = Path(cache) if cache is not None else cache_dir()
    wanted = [(f, s) for s in sources_of(name) for f in SOURCES[s].files]
    missing = [path for (path, _, origin), _ in wanted if origin is None and not mirror]
    if missing:
        homes = sorted({SOURCES[s].home for (p, _, o), s in wanted if o is None})
        raise SettingsError(
            f"{len(missing)} file(s) of {name!r} (first {missing[0]}) have no download of their own: give a "
            f"mirror (--mirror URL or LOCMAP_MIRROR) or get them from {', '.join(homes)}"
        )
    paths = []
    for (path, sha256, origin), _ in wanted:
        url = f"{mirror.rstrip('/')}/{path}" if mirror else origin
        target = root / path
        try:
            pooch.retrieve(
                url,
                known_hash=f"sha256:{sha256}",
                fname=target.name,
                path=target.parent,
                progressbar=progress and sys.stderr.isatty(),
            )
        except ValueError as e:
            if "hash" in str(e).lower():
                raise InputError(
                    f"{url}: SHA-256 differs from the registry's for {path}; file refused"
                ) from None
            raise
        except OSError as e:  # requests' errors derive from OSError: no server, 404, refused
            raise InputError(f"{url}: download of {path} failed: {e}") from None
        paths.append(target)
    return paths


SOURCES: dict[str, Source] = {
    "carmen": Source(
        "http://radish.sourceforge.net/",
        "Radish: free for research, cite the contributors",
        files("""
carmen/README-source.md
    03d17d0e12f7925c0210c5bb19e7b9c92e37870992dfc20eae7e05521c304227
carmen/aces-corrected.log.gz
    5434d44384166250608a64d3a8c32de84512f82c46cb60a2657f138592024569
carmen/freiburg-079-corrected.log.gz
    0631d30baf4b9d1d209af47da9096e876e1b4cb3d5a2d68ef9c39c5a2360a466
carmen/intel-corrected.log.gz
    71bef16e9926506cf7417995ef35ace09dbd5de067fd042a3aab85188b5480dc
"""),
    ),
    "gnss": Source(
        "https://github.com/Stanford-NavLab/gnss_lib_py",
        "GSDC data: Kaggle competition terms; RINEX: GSI GEONET via RTKLIB (BSD-2)",
        files("""
gnss/android/google_decimeter_2021__Pixel4_GnssLog.txt
    11b6dcf9876ec51398a339399a10245278f278e9bbb4e50b12e0b4c6c9b51943
gnss/android/google_decimeter_2021__Pixel4_derived.csv
    2ea69c2a03652eae1a86aa1465968edc2c4cf4ca2f0def484c5efe335d727034
gnss/android/google_decimeter_2021__Pixel4_ground_truth.csv
    9809f03dfed4f773450d0fddca41d1021591f4fe9436968b4768c78a5581938d
gnss/android2023/google_decimeter_2023__device_gnss.csv
    a675a1e99b8808e09e2360c77606641e8bec4282e250563eece309921904cfc5
gnss/android2023/google_decimeter_2023__gnss_log.txt
    83b5986e12c9d4f44de9745c68f591d669a83d239575188982b5b22f0015b567
gnss/android2023/google_decimeter_2023__ground_truth.csv
    02c42837a8a8cfdabe6d14f5b638f4d5e1b55a739cd082db034a8a80310adb3c
gnss/rinex/07590920.05n
    eb26dce205b59269147035be49db481d38dc51bb8601dac6e84c0c868bb8094a
    https://raw.githubusercontent.com/tomojitakasu/RTKLIB/master/test/data/rinex/07590920.05n
gnss/rinex/07590920.05o
    8474af556633e9c03293a8fb1e2c1f55180b42336b17574a84fda06eb6a02f9e
    https://raw.githubusercontent.com/tomojitakasu/RTKLIB/master/test/data/rinex/07590920.05o
"""),
    ),
    "icp": Source(
        "https://graphics.stanford.edu/data/3Dscanrep/",
        "Stanford 3D Scanning Repository: research use, cite Stanford",
        files("""
icp/bunny/bun0.pcd
    d714de14c068adad5577db8129dbfd9455b0bda78ad4c03d68d988e693a2c04d
icp/bunny/bun01.pcd
    6e4a20650118ab9195f774784518f87e1920202791b6f6da5159bb4dcf94a501
icp/bunny/bun02.pcd
    76ec5de537b497abbdcb53c670c4ba9fe151e426feab29efd6bc08586bc2ced7
icp/bunny/bun03.pcd
    e5d6c5618fb4976a1ee7f65aa23fb28d455df6c73bb4c9f12ec0fb4299272413
icp/bunny/bun4.pcd
    11c29f96e049e88f650cf215eb38a84ef9f9478a8c470f2605c72dde751da81c
icp/bunny/bunny.pcd
    f5418a140de7a21adc8a46b83bca8ee05b0ebd5a5fe3ca8a0925bcb6535ed511
"""),
    ),
    "imu_gnss": Source(
        "https://starslab.ca/enav-planetary-dataset/",
        "CC BY 4.0 (Lamarre et al., IJRR 2020)",
        files("""
imu_gnss/canadian_planetary_run3/global-pose-utm.txt
    0e9e957ada3d482971afcfe29cece5eafbef04fb16b36a09b3e7c2694a2761d0
imu_gnss/canadian_planetary_run3/gnss_planetary.mat
    b083263c1cdda29d85ab8b7967b510a58998b1d873389e53d49bc6318c60a21b
imu_gnss/canadian_planetary_run3/gps-latlong.txt
    60ccc42b13934f926f5644416a600c617e320dd15e0707bfdc572e0e38c72f4a
imu_gnss/canadian_planetary_run3/gps-utm18t.txt
    e13d76339139d60e9c5a9c65af045736f5ea2a54c1c416ad083005347846c536
imu_gnss/canadian_planetary_run3/imu_planetary.mat
    1c51ff3653367e3ca9fd593e9a4d3f245dc666526207c9759891c5edd2eacd1c
imu_gnss/canadian_planetary_run3/posecov_gt_data.csv
    42054dfe4b304bda73ea6292128b7ad3bafdbc57b054ecac9e4b1e4995e80c6f
"""),
    ),
    "mines": Source(
        "https://openslam-org.github.io/tinyslam.html",
        "tinySLAM / CoreSLAM data (LGPL with the code)",
        files("""
mines/exp1.dat
    310905b806c06781c053c492ed7c77ffbf3fc7a7e83231c723490b6f7a272190
"""),
    ),
    "mrclam": Source(
        "http://asrl.utias.utoronto.ca/datasets/mrclam/",
        "research use, cite Leung et al., IJRR 2011",
        files("""
mrclam/MRCLAM_Dataset1/Barcodes.dat
    11049b54d75d8142297fe6473686dc406e0d74312b1dc679c6f3c3d826328a0b
mrclam/MRCLAM_Dataset1/Landmark_Groundtruth.dat
    682c416aafb066992e964ef4233ee9054f41f0e18501409bf5efd005fef152d8
mrclam/MRCLAM_Dataset1/Robot1_Measurement.dat
    3257dd730fe65773e0a093c2aa45da998ab8c790f666d0477f6976d03aef1abf
mrclam/MRCLAM_Dataset1/Robot1_Odometry.dat
    51a3f6362684a3993c50fcde83fd89eac49f68acd1568cb2f399680b88afab81
mrclam/MRCLAM_Dataset1/Robot2_Measurement.dat
    af9746edb6d6023aebb4a09105988db9b530391de2de4f9041ecea30977472e6
mrclam/MRCLAM_Dataset1/Robot2_Odometry.dat
    a4c26b277cfdb984f2172560d49dddd4bbddcfedaeaf23daa87928cd8167d1e2
mrclam/MRCLAM_Dataset1/Robot3_Measurement.dat
    2ad96e0d6a4fab5ee165ddb946c554ee0d80aeaf4def12621139b48410fb4a84
mrclam/MRCLAM_Dataset1/Robot3_Odometry.dat
    787fe8b11d2506d764c16db6265b63ce6cca8301bc257a70f1470b46b00dd26f
mrclam/MRCLAM_Dataset1/Robot4_Measurement.dat
    4a8cb16e910b963e3614b12e08ad87a392078df61b5e81dc22074658f5e59568
mrclam/MRCLAM_Dataset1/Robot4_Odometry.dat
    74b824e3cf3ac1dc1b9bcd1623174088256810c64f98d1debd8ac2ed721cfb02
mrclam/MRCLAM_Dataset1/Robot5_Measurement.dat
    31813e405d86e6a0de5243bea2ce39035f6daef0a54e0fd8949d14333f8a6593
mrclam/MRCLAM_Dataset1/Robot5_Odometry.dat
    689313f51d214ce4d858fbce526b505c08ef5ab850e0758d6163721d0d9064dc
mrclam/MRCLAM_Dataset7/Barcodes.dat
    3448dfa8fdf7c6e52c4d778c9e3166a704fc1b3f388e5f274532ff1af3b37362
mrclam/MRCLAM_Dataset7/Landmark_Groundtruth.dat
    3ced51810a265804d0785306f9cae4b3da0075db1b0d341395881b0e14af8bd2
mrclam/MRCLAM_Dataset7/Robot1_Groundtruth.dat
    d2b3594d9aaab6afb00fde6f3525fa0210969ab5dc04b568b998bac9ce1149c0
mrclam/MRCLAM_Dataset7/Robot1_Measurement.dat
    d4308f262fd0fe6b6ac6acc7f174880d849966146fd681c2569da5f25248f1bc
mrclam/MRCLAM_Dataset7/Robot1_Odometry.dat
    1ceab23977b9125336d672c35a87323a5c3c849ac2e5cbd0281b1a258fb3427e
mrclam/MRCLAM_Dataset7/Robot2_Groundtruth.dat
    78343b671c686b36975a7cb1bba96030fa05265f147904754130a665b3ea7f2e
mrclam/MRCLAM_Dataset7/Robot2_Measurement.dat
    f2344ea30ff7df50e7493dae985ec1c9df8f0f74d98a258332aa072f8083b534
mrclam/MRCLAM_Dataset7/Robot2_Odometry.dat
    a38d562ff79e081c5071facea52ee39ee09f3c308e630e61b2fe8b8ed3ecbd73
mrclam/MRCLAM_Dataset7/Robot3_Groundtruth.dat
    277e076cda04ca117eed1b7977e7366a878b0764a302e27c324cd2fd68e9889f
mrclam/MRCLAM_Dataset7/Robot3_Measurement.dat
    aaffb457a1c47f7a7e25ad475f64c892e303db5295292c79a1021df29c1f7cb9
mrclam/MRCLAM_Dataset7/Robot3_Odometry.dat
    f6a74a334a7b6d94bea7ab0fdcf88f6bee5580c05801584eb20b93e14985f198
mrclam/MRCLAM_Dataset7/Robot4_Groundtruth.dat
    525c1be3ae91d2badf93dfb5c007146c606bac1b97c81e8008e9330a109ea75c
mrclam/MRCLAM_Dataset7/Robot4_Measurement.dat
    5fa013eef5c21a12b097ec8942f315be421527de6621999f888f19f67accb9f6
mrclam/MRCLAM_Dataset7/Robot4_Odometry.dat
    826e872c995906eb965214e6f7f954f94f7e43103b9391f38a829ec0cd0c8f03
mrclam/MRCLAM_Dataset7/Robot5_Groundtruth.dat
    b385bcfdc18a4cb7f59a8db23b08835f69922f6b8293ef54708e110403e6c2e0
mrclam/MRCLAM_Dataset7/Robot5_Measurement.dat
    72d20322a19da20302712757f05c9c039a9048b6f3b509be23832e0b0a6a4951
mrclam/MRCLAM_Dataset7/Robot5_Odometry.dat
    b68e1397feb15fb50ca08f3449809f909afb607410256fb8c97a9099c9ae6cc8
"""),
    ),
    "plaza": Source(
        "https://github.com/borglab/gtsam/tree/develop/examples/Data",
        "BSD (shipped with GTSAM); Djugash and Singh, CMU",
        files("""
plaza/Plaza1_.mat
    9ccbfec19942eabecfa3206bff983bf708b98d6c7db462d81c55376f92d75847
plaza/Plaza1_DR.txt
    41233e2e97d482c12a6cd074583c15fb47918d015a3d59e90d8b3b3cfba8b09d
    https://raw.githubusercontent.com/borglab/gtsam/develop/examples/Data/Plaza1_DR.txt
plaza/Plaza1_TD.txt
    56b6cdd86327da38143c0f2b2a3e4337908e1d3447c32b2897005ebbd3326be8
    https://raw.githubusercontent.com/borglab/gtsam/develop/examples/Data/Plaza1_TD.txt
"""),
    ),
    "posegraph": Source(
        "https://github.com/borglab/gtsam/tree/develop/examples/Data",
        "BSD (GTSAM) / public benchmarks (SE-Sync, dpgo)",
        files("""
posegraph/gtsam_example.graph
    388ea4254a2f999d63323051d1e11922dbcfa9c0703d180fa38df39ce3f46247
    https://raw.githubusercontent.com/borglab/gtsam/develop/examples/Data/example.graph
posegraph/gtsam_noisyToyGraph.txt
    9b2d2930cf50b2b2c756172f50c34503c41644e529727bd7a4960f6e785ff859
    https://raw.githubusercontent.com/borglab/gtsam/develop/examples/Data/noisyToyGraph.txt
posegraph/gtsam_optimizedNoisyToyGraph.txt
    08f1962a9aff2971151b31e9535df199d83de065a5f194f794e55451f95e4767
    https://raw.githubusercontent.com/borglab/gtsam/develop/examples/Data/optimizedNoisyToyGraph.txt
posegraph/gtsam_orientationsNoisyToyGraph.txt
    bc2ab0aae5cd3d07d639d1725714475bcae25f42300f1d78952c0f71b1abbe40
    https://raw.githubusercontent.com/borglab/gtsam/develop/examples/Data/orientationsNoisyToyGraph.txt
posegraph/gtsam_pose2example.txt
    578f33a41273d7e7be0bd542e9a6bc8963bbb86c33891f4851d07b633035ec8f
    https://raw.githubusercontent.com/borglab/gtsam/develop/examples/Data/pose2example.txt
posegraph/gtsam_pose3example.txt
    bd92c6ed222b75769c1301aae1290af66ea6172ac3266b341697980a4976eebb
    https://raw.githubusercontent.com/borglab/gtsam/develop/examples/Data/pose3example.txt
posegraph/gtsam_sphere2500.txt
    4b9418a300e6ec3ec0a4223e13b0febb068d18f9a008ebb59c1b9f262626e552
    https://raw.githubusercontent.com/borglab/gtsam/develop/examples/Data/sphere2500.txt
posegraph/gtsam_sphere2500_groundtruth.txt
    b9cfd29c951586bf9afc09bb8f88bf67b7436e6c988a3e208e126e7d77b4520a
    https://raw.githubusercontent.com/borglab/gtsam/develop/examples/Data/sphere2500_groundtruth.txt
posegraph/gtsam_toyExample.g2o
    d3f97f27670fd890c6c53a8c58f0a12e53417a4c7198dcf84d425892eba820b9
    https://raw.githubusercontent.com/borglab/gtsam/develop/examples/Data/toyExample.g2o
posegraph/gtsam_w100.graph
    00e68e8ba3985213814862f53a533916a005c2b40d374d840f6d069d91abaa06
    https://raw.githubusercontent.com/borglab/gtsam/develop/examples/Data/w100.graph
posegraph/input_M3500_g2o.g2o
    1883593980e602b11bd0ba95799c969e59ee8a6892bdb2a3a48f495459efe9d8
posegraph/intel.g2o
    3e0724c048e0ba524be9dd268a8b78e19a2497043143584cbb61310638b15c4b
posegraph/manhattan.g2o
    6ae8d30971720c1af24a00c4b2dd5c5ddafbbbe488bfc771145c47decbffb248
posegraph/parking-garage.g2o
    3ac0a31bfb601d7455d451e2546655cb5dececf51a7823f57c8a7e0fe1ca6527
posegraph/smallGrid3D.g2o
    9ea56c2ad1ebcc322560eb2f8d83cb3a60f99e2e2acc35e097b1162cdbafd649
posegraph/sphere2500.g2o
    104ab57593394f24351d9f692f3b923f8b98fff1eb638c64356cf5049e06cf3c
posegraph/tinyGrid3D.g2o
    c341eb0d09f7556b337be5a62b9354384885333a25fa718fd699fafb19620493
"""),
    ),
    "trajectories": Source(
        "https://github.com/MichaelGrupp/evo/tree/master/test/data",
        "GPL-3.0 (evo's test data); KITTI CC BY-NC-SA 3.0; TUM CC BY 4.0",
        files("""
trajectories/KITTI_00_ORB.txt
    13437093039ccd585d03feb327a6f809a5e12a05a3be33d26192025411eded10
    https://raw.githubusercontent.com/MichaelGrupp/evo/master/test/data/KITTI_00_ORB.txt
trajectories/KITTI_00_gt.txt
    90791a4113df979b149fa9e1104e960ea59f525a8318a202dbb6aec1a3d88793
    https://raw.githubusercontent.com/MichaelGrupp/evo/master/test/data/KITTI_00_gt.txt
trajectories/KITTI_00_gt_times.txt
    99a2899466cdc28dd292b4856d214a8b0aab035b91b02bb6afcb4ff363e7d421
    https://raw.githubusercontent.com/MichaelGrupp/evo/master/test/data/KITTI_00_gt_times.txt
trajectories/freiburg1_xyz-groundtruth.txt
    aac0319a6ef4e1cdf61e779d2152b95aa7e9f7b1749d6d18717b43ddabffede2
    https://raw.githubusercontent.com/MichaelGrupp/evo/master/test/data/freiburg1_xyz-groundtruth.txt
trajectories/freiburg1_xyz-rgbdslam.txt
    bbcd66c6e19e6037ee550c66d307c9a008ed29ef8bd9baa6bbda119a1a51a3ee
    https://raw.githubusercontent.com/MichaelGrupp/evo/master/test/data/freiburg1_xyz-rgbdslam.txt
"""),
    ),
    "victoria_park": Source(
        "http://www-personal.acfr.usyd.edu.au/nebot/victoria_park.htm",
        "research use, cite Guivant and Nebot, 2001",
        files("""
victoria_park/VictoriaParkSinSincronizar.mat
    8e5212b3028d40f64dcf7b43f68f89e67ea4b0c0b3ec01835997381fe9d96997
victoria_park/aa3_dr.mat
    6ce2c4f757023b7d275cc14f24ff2ffcca21ea68cfa360bc854e620a706eb358
victoria_park/aa3_gpsx.mat
    521fc4c6e0ea3851ffb463c3d9c0578044e9178c4fb87f37c703bb587f38c755
victoria_park/gtsam_victoria_park.txt
    10596bac625acfe009080748b0ec9993fc9925a93370878c20288a22eeee5253
    https://raw.githubusercontent.com/borglab/gtsam/develop/examples/Data/victoria_park.txt
victoria_park/info.txt
    f802e074e3697b2a2f22addd0b6b227fd4b21b12a11aa111425b2b0d807b50e2
"""),
    ),
}
