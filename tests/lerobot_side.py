"""The LeRobot side of the LeRobot tests, run by `tests/lerobot_env.py` in the separate
environment that holds LeRobot's own packages (their pins conflict with ours), never
imported by the test suite itself. Each command prints one JSON object.

    load ROOT           LeRobotDataset reads our export: episodes, frames, actions, tasks
    write ROOT          LeRobot's writer makes a dataset of another robot (an end effector
                        moving continuously, a gripper closing and opening), and says the
                        pick and place points the camera sees
    viz ROOT OUT        LeRobot's dataset visualiser (Rerun) saves episode 0 as an .rrd

PyPI's torchvision wheels are CUDA builds; beside the CPU torch their C++ ops do not load,
and torchvision 0.28 then fails at import while registering fake kernels for two of them
(`nms`, `qnms`). LeRobot's dataset code uses none of those ops (only transforms), so the
two schemas are declared first and torchvision imports as it would with its ops.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import torch

_LIB = torch.library.Library("torchvision", "DEF")
for _op in ("nms", "qnms"):
    _LIB.define(f"{_op}(Tensor dets, Tensor scores, float iou_threshold) -> Tensor")

# the foreign robot's camera: pinhole, looking straight down from 1 m over the origin
WIDTH, HEIGHT, FOCAL = 128, 96, 100.0
CAMERA_POSITION = (0.0, 0.0, 1.0)
CAMERA_ROTATION = (1.0, 0.0, 0.0, 0.0)  # xyzw: 180 degrees about x, so z looks down
FPS = 10


def load(root: str) -> dict:
    from ledataset.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset("local/llara-export", root=root)
    episodes = ds.meta.episodes
    frames = []
    for i in range(len(ds)):
        item = ds[i]
        frames.append(
            {
                "episode_index": int(item["episode_index"]),
                "frame_index": int(item["frame_index"]),
                "task": item["task"],
                "action": item["action"].tolist(),
                "action_image": item["action.image"].tolist(),
                "done": bool(item["next.done"]),
                "front_mean": float(item["observation.images.front"].mean()),
                "front_shape": list(item["observation.images.front"].shape),
                "top_shape": list(item["observation.images.top"].shape),
            }
        )
    return {
        "total_episodes": ds.meta.total_episodes,
        "total_frames": ds.meta.total_frames,
        "fps": ds.fps,
        "episodes": [
            {
                "episode_index": int(e["episode_index"]),
                "from": int(e["dataset_from_index"]),
                "to": int(e["dataset_to_index"]),
                "tasks": list(e["tasks"]),
                "episode_id": e["llara/episode_id"],
            }
            for e in episodes
        ],
        "frames": frames,
        "action_names": ds.meta.features["action"]["names"],
    }


def _project(point: np.ndarray) -> tuple[float, float]:
    # camera frame from world: rotation of 180 degrees about x flips y and z
    x, y, z = point[0] - CAMERA_POSITION[0], -(point[1] - CAMERA_POSITION[1]), -(point[2] - CAMERA_POSITION[2])
    return FOCAL * x / z + WIDTH / 2, FOCAL * y / z + HEIGHT / 2


def write(root: str) -> dict:
    from ledataset.datasets.lerobot_dataset import LeRobotDataset

    features = {
        "observation.images.overhead": {"dtype": "video", "shape": (HEIGHT, WIDTH, 3), "names": ["height", "width", "channels"]},
        "observation.state": {"dtype": "float32", "shape": (4,), "names": ["x", "y", "z", "gripper"]},
        "action": {"dtype": "float32", "shape": (4,), "names": ["x", "y", "z", "gripper"]},
    }
    ds = LeRobotDataset.create("local/foreign", fps=FPS, features=features, root=root, robot_type="toy_arm", use_videos=True)
    expected = []
    for e in range(2):
        start, grasp, release = np.array([0.1, 0.05 * e, 0.3]), np.array([-0.15, 0.1, 0.02]), np.array([0.2, -0.1 - 0.05 * e, 0.05])
        # approach (open), close at the grasp, carry (closed), open at the release, retreat
        path = [(start + (grasp - start) * s, 0.0) for s in np.linspace(0, 1, 8)]
        path += [(grasp, 1.0)]
        path += [(grasp + (release - grasp) * s, 1.0) for s in np.linspace(0.1, 1, 10)]
        path += [(release, 0.0)]
        path += [(release + np.array([0, 0, 0.1]) * s, 0.0) for s in np.linspace(0.1, 1, 4)]
        for position, gripper in path:
            image = np.full((HEIGHT, WIDTH, 3), 40, np.uint8)
            u, v = _project(position)
            image[max(0, int(v) - 2) : int(v) + 3, max(0, int(u) - 2) : int(u) + 3] = (255, 200, 0)
            state = np.array([*position, gripper], np.float32)
            ds.add_frame({"observation.images.overhead": image, "observation.state": state, "action": state, "task": "move the cube"})
        ds.save_episode()
        # the positions as float32, as the dataset stores them
        pick, place = (np.asarray(p, np.float32).astype(np.float64) for p in (grasp, release))
        expected.append({"pick": [c / d for c, d in zip(_project(pick), (WIDTH, HEIGHT))],
                         "place": [c / d for c, d in zip(_project(place), (WIDTH, HEIGHT))]})  # fmt: skip
    ds.finalize()
    camera = {"intrinsics": [FOCAL, FOCAL, WIDTH / 2, HEIGHT / 2], "position": list(CAMERA_POSITION), "rotation_xyzw": list(CAMERA_ROTATION)}
    return {"expected": expected, "camera": camera}


def viz(root: str, out: str) -> dict:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot.scripts.lerobot_dataset_viz import visualize_dataset

    ds = LeRobotDataset("local/llara-export", root=root)
    path = visualize_dataset(ds, episode_index=0, mode="local", save=True, output_dir=Path(out))
    return {"rrd": str(path), "bytes": Path(path).stat().st_size}


if __name__ == "__main__":
    command, *args = sys.argv[1:]
    result = {"load": load, "write": write, "viz": viz}[command](*args)
    print("LEROBOT-SIDE " + json.dumps(result))
