"""LeRobot dataset format v3.0, the parts of it llara-data writes and reads.

A LeRobot dataset is a folder:

    meta/info.json                               codebase_version, fps, features, paths, counts, splits
    meta/stats.json                              per feature: min, max, mean, std, count
    meta/tasks.parquet                           one row per task string (the index), task_index
    meta/episodes/chunk-000/file-000.parquet     one row per episode: length, tasks, where its rows
                                                 and video frames are, its own stats
    data/chunk-000/file-000.parquet              one row per frame
    videos/<feature>/chunk-000/file-000.mp4      one stream per camera, episodes one after another

Version 2.1 (read only) kept one data file and one video per episode
(`data/chunk-000/episode_000000.parquet`, `videos/chunk-000/<feature>/episode_000000.mp4`)
and its episodes and tasks as JSON lines (`meta/episodes.jsonl`, `meta/tasks.jsonl`).

What llara-data adds stays inside that layout: extra columns in `meta/episodes/`
(`llara/...`, the episode's identity), the cameras' calibration in each image feature's
`info`, and `meta/llara/`, which LeRobot's readers ignore: per episode what LeRobot's frames
cannot hold (the prompt with its placeholders and reference images, the objects, the
segmentation masks, the exact float64 poses and object poses), so
that `llara-data import lerobot` gives back the very episodes that were exported.
"""

from __future__ import annotations

CODEBASE_VERSION = "v3.0"
READABLE_VERSIONS = ("v3.0", "v2.1")
INFO_PATH = "meta/info.json"
STATS_PATH = "meta/stats.json"
TASKS_PATH = "meta/tasks.parquet"
CHUNK_FILE = "chunk-{chunk_index:03d}/file-{file_index:03d}"
EPISODES_PATH = "meta/episodes/" + CHUNK_FILE + ".parquet"
DATA_PATH = "data/" + CHUNK_FILE + ".parquet"
VIDEO_PATH = "videos/{video_key}/" + CHUNK_FILE + ".mp4"
LLARA_PATH = "meta/llara/" + CHUNK_FILE + ".parquet"  # our sidecar, one row per episode
V21_DATA_PATH = "data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet"
V21_VIDEO_PATH = "videos/chunk-{episode_chunk:03d}/{video_key}/episode_{episode_index:06d}.mp4"
V21_EPISODES_PATH = "meta/episodes.jsonl"
V21_TASKS_PATH = "meta/tasks.jsonl"
CHUNKS_SIZE = 1000  # files per chunk folder
DATA_FILES_SIZE_IN_MB = 100
VIDEO_FILES_SIZE_IN_MB = 200
FPS = 1  # one frame per decision step; our MCAP files log step t at t seconds too

VIEWS = {"front": "observation.images.front", "top": "observation.images.top"}
IMAGE_NAMES = ["height", "width", "channels"]
STATE = "observation.state"
ACTION = "action"
ACTION_IMAGE = "action.image"
DONE = "next.done"  # true on an episode's last frame, the observation after its last action
POSE_NAMES = ["x", "y", "z", "qx", "qy", "qz", "qw"]
ACTION_NAMES = [f"pick.{n}" for n in POSE_NAMES] + [f"place.{n}" for n in POSE_NAMES]
ACTION_IMAGE_NAMES = ["pick.u", "pick.v", "place.u", "place.v", "rotation_deg"]
STATE_NAMES = [f"end_effector.{n}" for n in POSE_NAMES]
INDEX_FEATURES = {  # every LeRobot dataset has these
    "timestamp": {"dtype": "float32", "shape": [1], "names": None},
    "frame_index": {"dtype": "int64", "shape": [1], "names": None},
    "episode_index": {"dtype": "int64", "shape": [1], "names": None},
    "index": {"dtype": "int64", "shape": [1], "names": None},
    "task_index": {"dtype": "int64", "shape": [1], "names": None},
}
# Columns llara-data adds to meta/episodes: the identity of each exported episode.
IDENTITY = ("episode_id", "source", "source_path", "task", "partition", "seed", "split")
IDENTITY_COLUMN = "llara/{}"

VIDEO_CODEC = "libx264"  # H.264: decoded by every LeRobot reader (torchcodec, PyAV) and by browsers
VIDEO_CODEC_NAME = "h264"
PIX_FMT = "yuv420p"
GOP = 2  # a key frame every two frames, as LeRobot encodes, so any frame decodes quickly
CRF = 18


def chunk_file(number: int) -> tuple[int, int]:
    """The (chunk_index, file_index) of the `number`-th file of a kind."""
    return divmod(number, CHUNKS_SIZE)
