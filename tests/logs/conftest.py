"""Small factories for episode-log tests: an episode and synthetic RGB-D observations."""

from __future__ import annotations

import numpy as np
import pytest

from evaltool.data.episode import Episode, Goal, Instruction, SubInstruction
from evaltool.data.observation import CameraIntrinsics, Observation
from evaltool.data.pose import camera_pose_habitat


def make_episode(eid: str = "42") -> Episode:
    return Episode(
        episode_id=eid,
        scene_id="mp3d/abc/abc.glb",
        start_position=np.array([1.0, 0.0, 2.0]),
        start_rotation=(0.0, 0.0, 0.0, 1.0),
        goals=(Goal(position=np.array([3.0, 0.0, -1.0]), radius=3.0),),
        instruction=Instruction(text="walk past the couch and stop at the door", tokens=(4, 5, 6)),
        reference_path=np.array([[1.0, 0.0, 2.0], [3.0, 0.0, -1.0]]),
        sub_instructions=(SubInstruction("walk past the couch", ("couch",)),),
        gt_locations=np.array([[1.0, 0.0, 2.0], [2.0, 0.0, 0.5], [3.0, 0.0, -1.0]]),
        split="val_unseen",
    )


def make_observation(i: int, with_rgb: bool = True) -> Observation:
    intr = CameraIntrinsics.from_hfov(90.0, 32, 24)
    yy, xx = np.mgrid[0:24, 0:32]
    depth = (0.5 + 0.01 * xx + 0.1 * yy + 0.001 * i).astype(np.float32)
    depth[0, 0] = 0.0  # invalid pixel
    rgb = np.stack([xx * 8, yy * 10, np.full_like(xx, 7 * i)], axis=-1).astype(np.uint8) if with_rgb else None
    return Observation(depth=depth, intrinsics=intr, T_world_camera=camera_pose_habitat([1.0, 1.5, 2.0 - 0.25 * i], 0.1 * i), rgb=rgb)


@pytest.fixture
def episode() -> Episode:
    return make_episode()
