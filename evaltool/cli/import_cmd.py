"""``evaltool import``: a ROS1/ROS2 bag or ROS2 MCAP -> one episode log (.mcap)."""

from __future__ import annotations

import argparse

_OVERRIDES = (
    ("--depth-topic", "depth_topic", "depth image topic (sensor_msgs/Image or CompressedImage)"),
    ("--color-topic", "color_topic", "colour image topic"),
    ("--depth-info-topic", "depth_info_topic", "CameraInfo topic of the depth stream"),
    ("--color-info-topic", "color_info_topic", "CameraInfo topic of the colour stream"),
    ("--pose", "pose", "pose source: tf, odom, pose or static"),
    ("--pose-topic", "pose_topic", "Odometry / PoseStamped topic for --pose odom / pose"),
    ("--world-frame", "world_frame", "fixed frame of the poses (ROS, z up)"),
    ("--base-frame", "base_frame", "robot base frame"),
    ("--camera-frame", "camera_frame", "optical frame of the depth camera in tf"),
    ("--time-source", "time_source", "header (stamps) or log (receive times)"),
)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("import", help="import a ROS1/ROS2 bag or ROS2 MCAP as an episode log")
    p.add_argument("src", help="a .bag file, a ROS2 bag folder or a .mcap file")
    p.add_argument("--profile", help="shipped profile (realsense, nav2) or a YAML file")
    p.add_argument("--instruction", required=True, help="the episode's instruction text")
    p.add_argument("-o", "--output", required=True, help="episode log to write (.mcap)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --output that is not an evaltool episode log")
    p.add_argument("--episode-id", help="episode id (default: the source's file name)")
    p.add_argument("--goal", help="goal position x,y,z in metres, Habitat frame (y up)")
    p.add_argument("--compression", choices=("zstd", "lz4", "none"), default="zstd", help="chunk compression")
    p.add_argument("--depth-encoding", choices=("16UC1", "32FC1"), default="16UC1", help="16UC1 mm or 32FC1 m")
    p.add_argument("--max-frames", type=int, help="import at most this many frames / pose samples")
    p.add_argument("--sync-tolerance", type=float, help="colour-to-depth pairing tolerance (s)")
    p.add_argument("--pose-tolerance", type=float, help="how long a transform may be held past its samples (s)")
    for flag, _, text in _OVERRIDES:
        p.add_argument(flag, help=text)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    import math
    from pathlib import Path

    from evaltool.extras import require

    require("logs", "evaltool import")
    from evaltool.errors import ConfigError
    from evaltool.io.outputs import check_output_file, check_plain_name, is_episode_log
    from evaltool.logs.importer import import_log
    from evaltool.logs.writer import LogConfig

    goal = None
    if args.goal is not None:
        try:
            goal = tuple(float(v) for v in args.goal.split(","))
        except ValueError:
            goal = ()
        if len(goal) != 3 or not all(math.isfinite(v) for v in goal):
            raise ConfigError(f"--goal: expected three finite numbers x,y,z (m), got {args.goal!r}")
    if args.max_frames is not None and args.max_frames < 1:
        raise ConfigError(f"--max-frames = {args.max_frames}: expected >= 1 (omit it to import every frame)")
    for flag, value in (("--sync-tolerance", args.sync_tolerance), ("--pose-tolerance", args.pose_tolerance)):
        if value is not None and not (math.isfinite(value) and value >= 0):
            raise ConfigError(f"{flag} = {value}: expected a finite number of seconds >= 0")
    if args.episode_id is not None:  # a run replaying logs reads <log_dir>/<episode id>.mcap
        check_plain_name(args.episode_id, key="--episode-id")
    profile_file = args.profile if args.profile and Path(args.profile).is_file() else None
    check_output_file(args.output, inputs=[args.src, profile_file], overwrite=args.overwrite, what="--output",
                      ours=is_episode_log)
    check_output_file(f"{args.output}.partial", inputs=[args.src, profile_file], overwrite=args.overwrite,
                      what="--output's temporary file", ours=is_episode_log)  # written, then renamed or removed
    overrides = {key: getattr(args, key) for _, key, _ in _OVERRIDES}
    overrides.update(max_frames=args.max_frames, sync_tolerance_s=args.sync_tolerance, pose_tolerance_s=args.pose_tolerance)
    report = import_log(
        args.src,
        args.profile,
        args.instruction,
        args.output,
        overrides=overrides,
        episode_id=args.episode_id,
        goal=goal,
        log_config=LogConfig(compression=args.compression, depth_encoding=args.depth_encoding, rgb_format="png"),
    )
    print(
        f"wrote {report.output}: {report.frames} frames, {report.steps} steps, "
        f"{report.color_paired} with colour, {report.dropped} dropped (no pose)"
    )
    for s in report.stand_ins:
        print(f"stand-in: {s}")
    return 0
