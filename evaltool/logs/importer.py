"""``evaltool import``: a ROS1/ROS2 bag or ROS2 MCAP -> one episode log.

Pass 1 reads the small topics (tf, odometry / poses, camera info); pass 2 streams depth and colour in
time order, pairs each depth frame with the nearest colour frame within the tolerance (bounded memory),
looks the camera pose up at the frame time and writes the observation. ROS poses (z up, REP-103) are
converted to the Habitat world with ``R_HABITAT_FROM_ROS``; cameras stay in the OpenCV optical frame.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from evaltool.data.episode import Episode, Goal, Instruction
from evaltool.data.observation import CameraIntrinsics, Observation
from evaltool.data.pose import heading_to_quaternion
from evaltool.errors import LogError
from evaltool.logs import ros_msgs
from evaltool.logs.bags import connections_for, iter_decoded, open_bag, stamp_ns
from evaltool.logs.profiles import ImportProfile, load_profile
from evaltool.logs.tf import TfBuffer
from evaltool.logs.transforms import R_BODY_OPTICAL, T_HABITAT_FROM_ROS, make_T, yaw_of_ros_pose
from evaltool.logs.writer import EpisodeLogWriter, LogConfig

POSE_TYPES = {"odom": ("nav_msgs/msg/Odometry",), "pose": ("geometry_msgs/msg/PoseStamped",)}
TF_TYPES = ("tf2_msgs/msg/TFMessage",)


@dataclass(frozen=True)
class ImportReport:
    """What an import wrote: frames (observations), steps (pose records), pairings and stand-ins."""

    output: Path
    frames: int
    steps: int
    color_paired: int
    dropped: int
    stand_ins: tuple[str, ...] = ()


class _Poses:
    """T_world_base and T_base_camera (ROS frames) at query times, from tf, odometry, poses or a stand-in."""

    def __init__(self, profile: ImportProfile, tf: TfBuffer, base_frame: str):
        self.p = profile
        self.tf = tf
        self.base = base_frame
        self.tol = int(profile.pose_tolerance_s * 1e9)
        self.T_base_cam_static = make_T(R_BODY_OPTICAL, [0.0, 0.0, profile.camera_height_m])

    def sample_times(self) -> np.ndarray:
        parent = self.tf.parent_of(self.base)
        if parent is None:
            raise LogError(f"tf: no transform has {self.base!r} as its child", path=self.tf.path)
        return self.tf.edge_times(parent, self.base)

    def world_base(self, times: np.ndarray) -> np.ndarray:
        if self.p.pose == "static":
            return np.broadcast_to(np.eye(4), (len(times), 4, 4)).copy()
        if self.p.pose_interpolation == "nearest":
            st = self.sample_times()
            j = np.clip(np.searchsorted(st, times), 1, max(len(st) - 1, 1))
            j = np.where(np.abs(st[j - 1] - times) <= np.abs(st[np.minimum(j, len(st) - 1)] - times), j - 1, j)
            times = st[np.minimum(j, len(st) - 1)]
        return self.tf.lookup(self.p.world_frame, self.base, times, self.tol)

    def base_camera(self, times: np.ndarray) -> np.ndarray:
        if self.p.camera_frame is None:
            return np.broadcast_to(self.T_base_cam_static, (len(times), 4, 4)).copy()
        return self.tf.lookup(self.base, self.p.camera_frame, times, self.tol)


def _read_small(reader: Any, profile: ImportProfile, src: Path) -> tuple[TfBuffer, str, dict[str, CameraIntrinsics]]:
    tf = TfBuffer(src)
    base = profile.base_frame
    need_tf = profile.pose == "tf" or profile.camera_frame is not None
    if need_tf:
        conns = connections_for(reader, "/tf", path=src, types=TF_TYPES) if profile.pose == "tf" else []
        if "/tf" in reader.topics and not conns:
            conns = connections_for(reader, "/tf", path=src, types=TF_TYPES)
        if "/tf_static" in reader.topics:
            conns += connections_for(reader, "/tf_static", path=src, types=TF_TYPES)
        if not conns:
            raise LogError("the profile needs tf but the bag has neither /tf nor /tf_static", path=src)
        for conn, _, msg in iter_decoded(reader, conns, path=src):
            tf.add_tf_message(msg, static=conn.topic == "/tf_static")
    if profile.pose in POSE_TYPES:
        conns = connections_for(reader, profile.pose_topic, path=src, types=POSE_TYPES[profile.pose])
        for _, t_log, msg in iter_decoded(reader, conns, path=src):
            t = stamp_ns(msg) if profile.time_source == "header" else t_log
            pose = msg.pose.pose if profile.pose == "odom" else msg.pose
            child = (msg.child_frame_id if profile.pose == "odom" else "") or base
            base = child.lstrip("/")
            p, q = pose.position, pose.orientation
            tf.add(msg.header.frame_id or profile.world_frame, base, t, (p.x, p.y, p.z), (q.x, q.y, q.z, q.w))
    intr: dict[str, CameraIntrinsics] = {}
    for key, topic in (("depth", profile.depth_info_topic), ("color", profile.color_info_topic)):
        if topic:
            conns = connections_for(reader, topic, path=src, types=ros_msgs.INFO_TYPES)
            for _, t, msg in iter_decoded(reader, conns, path=src):
                intr[key] = ros_msgs.intrinsics_from_info(msg, f"{topic} at t={t} ns")
                break
    return tf, base, intr


def _decode_frame(msg: Any, msgtype: str, where: str, depth: bool) -> np.ndarray:
    if msgtype.endswith("CompressedImage"):
        return ros_msgs.from_compressed(msg, where, depth)
    return ros_msgs.depth_from_image(msg, where) if depth else ros_msgs.color_from_image(msg, where)


def import_log(
    src: str | Path,
    profile: ImportProfile | str | Path | None,
    instruction: str,
    output: str | Path,
    *,
    overrides: dict[str, Any] | None = None,
    episode_id: str | None = None,
    goal: tuple[float, float, float] | None = None,
    log_config: LogConfig | None = None,
) -> ImportReport:
    """Write an episode log from a robot log; returns what it wrote.

    ``profile`` is an ImportProfile, a shipped profile name (``realsense``, ``nav2``), a YAML path or
    ``None`` (defaults); ``overrides`` (profile field -> value, ``None`` ignored) take precedence.
    ``goal`` is a Habitat-frame position (m) recorded as the episode's goal (radius 3 m).
    """
    if not isinstance(profile, ImportProfile):
        profile = load_profile(profile, overrides)
    elif overrides:
        profile = load_profile(None, {**profile.__dict__, **{k: v for k, v in overrides.items() if v is not None}})
    src = Path(src)
    stand_ins: list[str] = []
    if profile.pose == "static":
        stand_ins.append("pose: static (no odometry in the source): identity base pose, not measured")
    if profile.depth_topic and profile.camera_frame is None:
        stand_ins.append(f"camera extrinsics: optical camera looking along base +x at {profile.camera_height_m} m, not from tf")
    cfg = log_config or LogConfig(rgb_format="png")
    meta = {"source": str(src), "profile": profile.name, "stand_ins": "; ".join(stand_ins) or "none"}
    cfg = LogConfig(**{**cfg.__dict__, "metadata": {**cfg.metadata, **meta}})
    with open_bag(src) as reader:
        tf, base, intr = _read_small(reader, profile, src)
        poses = _Poses(profile, tf, base)
        out = Path(output)
        tmp = out.with_name(out.name + ".partial")
        try:
            with EpisodeLogWriter(tmp, cfg) as writer:
                if profile.depth_topic:
                    report = _import_frames(reader, profile, poses, intr, writer, src, instruction, episode_id, goal)
                else:
                    report = _import_poses(profile, poses, writer, src, instruction, episode_id, goal)
            tmp.replace(out)
        finally:
            tmp.unlink(missing_ok=True)
    return ImportReport(out, *report, stand_ins=tuple(stand_ins))


def _episode(src: Path, instruction: str, episode_id: str | None, goal, position, heading) -> Episode:
    goals = () if goal is None else (Goal(position=np.asarray(goal, dtype=float), radius=3.0),)
    return Episode(
        episode_id=episode_id or src.stem,
        scene_id=f"real/{src.stem}",
        start_position=np.asarray(position, dtype=float),
        start_rotation=heading_to_quaternion(float(heading)),
        goals=goals,
        instruction=Instruction(text=instruction),
        reference_path=np.zeros((0, 3)),
        split="real",
        info={"source": str(src)},
    )


def _habitat(T_world_base: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) Habitat positions and (N,) headings of ROS base poses."""
    return (T_HABITAT_FROM_ROS @ T_world_base)[:, :3, 3], yaw_of_ros_pose(T_world_base)


def _import_poses(profile, poses: _Poses, writer, src, instruction, episode_id, goal) -> tuple[int, int, int, int]:
    if profile.pose == "static":
        raise LogError("nothing to import: no depth_topic and pose: static", path=src)
    times = poses.sample_times()
    ok = poses.tf.covered(profile.world_frame, poses.base, times, poses.tol)
    if not ok.any():
        raise LogError(
            f"tf: the chain {profile.world_frame} -> {poses.base} never connects at any of {len(times)} pose times "
            f"(tolerance {profile.pose_tolerance_s} s)",
            path=src,
        )
    times = times[ok]
    if profile.max_frames:
        times = times[: profile.max_frames]
    pos, head = _habitat(poses.world_base(times))
    writer.write_episode(_episode(src, instruction, episode_id, goal, pos[0], head[0]), int(times[0]))
    for i, t in enumerate(times):
        writer.write_step(int(t), i, pos[i], float(head[i]))
    return 0, len(times), 0, int((~ok).sum())


def _import_frames(reader, profile, poses: _Poses, intr, writer, src, instruction, episode_id, goal) -> tuple[int, int, int, int]:
    if "depth" not in intr:
        raise LogError(f"no CameraInfo message on {profile.depth_info_topic}", path=src)
    d_conns = connections_for(reader, profile.depth_topic, path=src, types=ros_msgs.IMAGE_TYPES)
    c_conns = connections_for(reader, profile.color_topic, path=src, types=ros_msgs.IMAGE_TYPES) if profile.color_topic else []
    tol = int(profile.sync_tolerance_s * 1e9)
    colors: deque[tuple[int, np.ndarray]] = deque()
    pending: deque[tuple[int, np.ndarray]] = deque()
    state = {"frames": 0, "paired": 0, "dropped": 0}

    def emit(t: int, depth: np.ndarray) -> None:
        if profile.max_frames and state["frames"] >= profile.max_frames:
            return
        rgb = None
        if colors:
            best = min(colors, key=lambda c: abs(c[0] - t))
            if abs(best[0] - t) <= tol:
                rgb = best[1]
                state["paired"] += 1
        times = np.array([t], dtype=np.int64)
        if profile.pose != "static" and not poses.tf.covered(profile.world_frame, poses.base, times, poses.tol)[0]:
            state["dropped"] += 1
            return
        Twb = poses.world_base(times)
        T_cam = T_HABITAT_FROM_ROS @ Twb[0] @ poses.base_camera(times)[0]
        pos, head = _habitat(Twb)
        i = state["frames"]
        if i == 0:
            writer.write_episode(_episode(src, instruction, episode_id, goal, pos[0], head[0]), t)
        extras = {}
        if rgb is not None and "color" in intr and intr["color"] != intr["depth"]:
            extras["rgb_intrinsics"] = intr["color"]
        obs = Observation(
            depth=depth, intrinsics=intr["depth"], T_world_camera=T_cam, timestamp_ns=t, rgb=rgb,
            agent_position=pos[0], agent_heading=float(head[0]), extras=extras,
        )  # fmt: skip
        writer.write_step(t, i, pos[0], float(head[0]))
        writer.write_observation(obs, t)
        state["frames"] += 1

    depth_topic = profile.depth_topic
    for conn, t_log, msg in iter_decoded(reader, d_conns + c_conns, path=src):
        t = stamp_ns(msg) if profile.time_source == "header" else t_log
        where = f"{conn.topic} at t={t} ns"
        if conn.topic == depth_topic:
            pending.append((t, _decode_frame(msg, conn.msgtype, where, depth=True)))
            # without colour (or after it stopped) nothing more can pair; bound what waits
            while pending and (not c_conns or len(pending) > 64):
                emit(*pending.popleft())
        else:
            colors.append((t, _decode_frame(msg, conn.msgtype, where, depth=False)))
            # a depth frame more than the tolerance older than this colour frame has seen all its candidates
            while pending and pending[0][0] + tol < t:
                emit(*pending.popleft())
        oldest = pending[0][0] if pending else t
        # a colour frame is never nearest once a newer one is no later than every waiting / future depth frame
        while len(colors) > 1 and colors[1][0] <= oldest:
            colors.popleft()
    while pending:
        emit(*pending.popleft())
    if state["frames"] == 0:
        raise LogError(f"no depth frame on {depth_topic} has a pose (dropped {state['dropped']})", path=src)
    return state["frames"], state["frames"], state["paired"], state["dropped"]
