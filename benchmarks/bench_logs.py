"""Episode-log read speed, side by side in one process.

1. Depth frames/s of ``EpisodeLogReader.observations()`` (decode to float32 metres + pose + intrinsics)
   next to a bare ``mcap`` ``iter_messages`` over the same depth channel of the same file (no decoding);
   goal: ratio >= 0.8. Also the same read with ``official_decoder=True`` (every frame through
   ``mcap_protobuf``'s DecoderFactory instead of the zero-copy parser; see ``evaltool.logs.protobuf``).
2. Trajectory-only read (``trajectory()``, what scoring does) of a 500-depth-frame log next to the full
   read, with the chunks and bytes mcap decompressed for each (counted by wrapping mcap's decompressor:
   benchmark instrumentation only) and the images the reader decoded.

Depth is 640x480: "noisy" adds Kinect-like noise (sigma = 2 mm * z^2) to a smooth
scene, "clean" is noise-free simulator-like depth (compresses ~20x, so decompression is nearly free and
fixed per-frame costs weigh more).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from evaltool.data.episode import Episode, Goal, Instruction
from evaltool.data.observation import CameraIntrinsics, Observation
from evaltool.data.pose import camera_pose_habitat
from evaltool.logs import schemas as S
from evaltool.logs.reader import EpisodeLogReader
from evaltool.logs.writer import EpisodeLogWriter, LogConfig

FRAMES = 500
REPEATS = 2


def write_log(path: Path, noisy: bool, compression: str, encoding: str = "16UC1") -> None:
    ep = Episode("bench", "gen/bench", np.zeros(3), (0.0, 0.0, 0.0, 1.0), (Goal(np.array([0.0, 0.0, -50.0])),), Instruction("go"), np.zeros((0, 3)))
    intr = CameraIntrinsics.from_hfov(79.0, 640, 480)
    rng = np.random.default_rng(0)
    yy, xx = np.mgrid[0:480, 0:640]
    with EpisodeLogWriter(path, LogConfig(compression=compression, depth_encoding=encoding)) as w:
        w.write_episode(ep)
        for i in range(FRAMES):
            t = i * 100_000_000
            base = (1.0 + 3.0 * yy / 480 + 0.3 * np.sin((xx + 7 * i) / 50.0)).astype(np.float32)
            depth = base + rng.normal(0.0, 0.002 * base**2).astype(np.float32) if noisy else base
            w.write_step(t, i, [0.0, 0.0, -0.1 * i], 0.0, None if i == 0 else "FORWARD", stop=i == FRAMES - 1, distance_to_goal=50 - 0.1 * i)
            w.write_observation(Observation(depth=depth, intrinsics=intr, T_world_camera=camera_pose_habitat([0, 1.5, -0.1 * i], 0.0)), t)
            w.write_decision(t, i, 0, "forward", cache_key=f"k{i}")


class DecompressCounter:
    """Wraps the zstandard / lz4 modules mcap's stream reader calls, counting chunks and bytes."""

    def __init__(self):
        import mcap.stream_reader as sr

        self.sr = sr
        self.chunks = 0
        self.bytes = 0
        counter = self

        class _Proxy:
            def __init__(self, mod):
                self._mod = mod

            def decompress(self, data, *args, **kwargs):
                out = self._mod.decompress(data, *args, **kwargs)
                counter.chunks += 1
                counter.bytes += len(out)
                return out

            def __getattr__(self, name):
                return getattr(self._mod, name)

        self.saved = (sr.zstandard, sr.lz4)
        sr.zstandard, sr.lz4 = _Proxy(sr.zstandard), _Proxy(sr.lz4)

    def reset(self):
        self.chunks = self.bytes = 0

    def restore(self):
        self.sr.zstandard, self.sr.lz4 = self.saved


def bare_depth(path: Path) -> int:
    from mcap.reader import make_reader

    n = 0
    with open(path, "rb") as f:
        for _ in make_reader(f).iter_messages(topics=[S.DEPTH.topic]):
            n += 1
    return n


def ours_depth(path: Path, official: bool = False) -> int:
    n = 0
    with EpisodeLogReader(path, official_decoder=official) as r:
        for obs in r.observations(decode_rgb=False):
            n += obs.depth.dtype == np.float32
    return n


def official_depth(path: Path) -> int:
    return ours_depth(path, official=True)


def best(fn, path: Path) -> tuple[float, int]:
    times, n = [], 0
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        n = fn(path)
        times.append(time.perf_counter() - t0)
    return min(times), n


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        for noisy, comp, enc in ((True, "zstd", "16UC1"), (True, "lz4", "16UC1"), (False, "zstd", "16UC1"), (False, "zstd", "32FC1")):
            path = Path(tmp) / f"bench_{comp}_{enc}_{'noisy' if noisy else 'clean'}.mcap"
            t0 = time.perf_counter()
            write_log(path, noisy, comp, enc)
            write_s = time.perf_counter() - t0
            label = f"{'noisy' if noisy else 'clean'} depth, {comp}"
            print(f"[{label}] {FRAMES} frames 640x480 {enc}, file {path.stat().st_size / 1e6:.1f} MB, written in {write_s:.1f} s")
            # interleave the two readers so both see the same machine load
            bare_t, ours_t, off_t = [], [], []
            for _ in range(REPEATS):
                t_b, n_b = best(bare_depth, path)
                t_o, n_o = best(ours_depth, path)
                t_f, n_f = best(official_depth, path)
                bare_t.append(t_b)
                ours_t.append(t_o)
                off_t.append(t_f)
            assert n_b == n_o == n_f == FRAMES
            fb, fo, ff = FRAMES / min(bare_t), FRAMES / min(ours_t), FRAMES / min(off_t)
            print(f"  depth read: bare mcap {fb:8.0f} frames/s | evaltool observations() {fo:8.0f} frames/s | ratio {fo / fb:.2f} (goal >= 0.80)")
            print(f"              with the official decoder factory {ff:8.0f} frames/s | ratio {ff / fb:.2f}")
            if not (noisy and comp == "zstd"):
                path.unlink()
                continue
            counter = DecompressCounter()
            try:
                counter.reset()
                t0 = time.perf_counter()
                with EpisodeLogReader(path) as r:
                    traj = r.trajectory()
                    traj_stats = r.stats
                traj_s = time.perf_counter() - t0
                traj_chunks, traj_bytes = counter.chunks, counter.bytes
                counter.reset()
                t0 = time.perf_counter()
                with EpisodeLogReader(path) as r:
                    r.trajectory()
                    nobs = sum(1 for _ in r.observations())
                    full_stats = r.stats
                full_s = time.perf_counter() - t0
            finally:
                counter.restore()
            print(f"  trajectory-only read: {traj_s * 1e3:7.1f} ms, {len(traj.positions)} steps, {traj_chunks} chunks / "
                  f"{traj_bytes / 1e6:.2f} MB decompressed, {traj_stats.images_decoded} images decoded")
            print(f"  full read:            {full_s * 1e3:7.1f} ms, {nobs} frames, {counter.chunks} chunks / "
                  f"{counter.bytes / 1e6:.2f} MB decompressed, {full_stats.images_decoded} images decoded")
            print(f"  trajectory-only / full time: {traj_s / full_s:.3f}")


if __name__ == "__main__":
    main()
