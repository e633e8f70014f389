"""Frame recognition: a privileged stand-in for the VLM's own recognition of landmarks in the RGB
frames of E_t.

A VLM that decides from the BEV and the last k camera frames recognises the landmarks it is asked
about in those frames, semantic map or not: "the couch is ahead, a little to the left, and looks
close", never where the couch is. A decision maker that reads no image (``language-rules``, and so
the ``vlm`` maker's fallback) gets that capability from this stand-in. For the instruction's
landmark labels (every sub-goal's, as the instruction manager extracted them; the maker picks those it
needs), :meth:`FrameRecognizer.sightings` gives the :class:`Sighting` of each recognised object in
each frame E_t holds at this decision: the label, its bearing from the agent's current heading, its
apparent size (share of the image) and the frame's age. Nothing else: no depth is read, no position,
distance or object id is given, and nothing is kept beyond E_t (a frame that left E_t is seen no more;
the instance images of the frames in E_t are cached only while they are there). The loop computes the
sightings when it builds a decision context and hands the maker plain data
(``DecisionContext.sightings``): nothing in it reaches the ground-truth handle or the scene.

Per frame, the instance image at the frame's camera pose (the simulator's renderer, every
``stride``-th pixel) is read through the :class:`~evaltool.agent.truth.GroundTruth` handle
(``instances_at``), as is which object each id is, of which category. An object of the category a label names with at least
``min_pixels`` pixels (full-resolution count) is recognised unless missed (``miss_rate``); a visible
object of a look-alike category (the oracle segmenter's pairs) is recognised as the label with
probability ``confusion_rate``. The draws are seeded by (seed, episode, frame, object, label): the
same frame seen at two decisions gives the same sightings.

Bearing: of the object's pixel centroid's ray, projected on the floor plane, from the agent's heading
now (radians, positive to the left, the egocentric convention of
:func:`~evaltool.geometry.egocentric.to_egocentric`); a frame taken before a turn gives the bearing
the object had then, turned into the current heading (the translation since, at most k actions, is
not corrected: the maker has no metric position to correct it with).
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass

import numpy as np

from evaltool.configs import check_probabilities
from evaltool.data.pose import habitat_to_plane
from evaltool.errors import ConfigError, PerceptionError
from evaltool.geometry.egocentric import to_egocentric
from evaltool.perception.segmenters.oracle import LOOKALIKES
from evaltool.scenes.lookup import scene_category


@dataclass(frozen=True)
class FrameRecognitionConfig:
    """Attributes:
    enabled: recognise landmarks in E_t at all (bool; off: the maker sees no sightings).
    min_pixels: an object needs this many pixels in a frame to be recognised (count, full resolution).
    miss_rate: probability that a recognisable object of an asked label is not recognised (0-1).
    confusion_rate: probability that a visible look-alike of an asked label is recognised as it (0-1).
    stride: the instance image of each frame is read at every ``stride``-th pixel along both axes
        (pixels; sizes and bearings are those of the full image up to that sampling). Each new frame
        of E_t is cast once more for it: at 4 on R2R-CE's 256x256 camera that is a 64x64 cast per
        action, about a quarter more CPU time per action than without recognition (at 2, about three
        quarters more; docs/ablations.md, "Frame recognition", for what the stride changed).
    seed: noise seed (combined with the episode, the frame, the object and the label).
    """

    enabled: bool = True
    min_pixels: int = 50
    miss_rate: float = 0.05
    confusion_rate: float = 0.3
    stride: int = 4
    seed: int = 0

    def __post_init__(self):
        check_probabilities(self, ("miss_rate", "confusion_rate"), "recognition")
        if self.min_pixels < 1:
            raise ConfigError(f"recognition.min_pixels = {self.min_pixels!r}: expected a count >= 1")
        if self.stride < 1:
            raise ConfigError(f"recognition.stride = {self.stride!r}: expected pixels >= 1")


@dataclass(frozen=True)
class Sighting:
    """One recognised object in one frame of E_t: what a VLM could say of it, and no more.

    Attributes:
        label: the asked label it was recognised as.
        bearing: direction from the agent's current heading (rad, positive to the left).
        size: apparent size, the share of the image its pixels cover (0-1).
        age: frames back from the latest frame of E_t (0 = the latest).
    """

    label: str
    bearing: float
    size: float
    age: int


class FrameRecognizer:
    """The stand-in of one episode (see the module); ``truth`` is the ground-truth handle, the one
    source of each frame's instance image (:meth:`~evaltool.agent.truth.GroundTruth.instances_at`)."""

    name = "frame-recognition"
    privileged = True

    def __init__(self, config: FrameRecognitionConfig, truth, episode_id: str = ""):
        if truth is None:
            raise PerceptionError("frame recognition needs the simulator's ground truth (none given)")
        self.config, self.truth = config, truth
        self._episode = zlib.crc32(str(episode_id).encode())
        self._frames: dict[tuple, dict[int, tuple[int, float, float, np.ndarray]]] = {}  # frame -> objects

    @staticmethod
    def stand_ins_of(config: FrameRecognitionConfig) -> tuple[str, ...]:
        c = config
        return (f"frame recognition: privileged (the instruction's landmarks in the frames of E_t from the simulator's instance "
                f"image: label, bearing, apparent size; no position; miss {c.miss_rate:g}, look-alike confusion "
                f"{c.confusion_rate:g}, >= {c.min_pixels} px) instead of the VLM's own recognition",)

    @property
    def stand_ins(self) -> tuple[str, ...]:
        return self.stand_ins_of(self.config)

    # --- one frame ----------------------------------------------------------------------------------
    @staticmethod
    def _key(frame) -> tuple:
        T = np.asarray(frame.T_world_camera, dtype=float)
        return (frame.extras.get("step", frame.timestamp_ns), T.tobytes())

    def _objects(self, frame) -> dict[int, tuple[int, float, float, np.ndarray]]:
        """Object id -> (pixels at full resolution, centroid u, share of the image, its world ray)
        of one frame's recognisable objects (at least ``min_pixels``)."""
        s = self.config.stride
        ids = np.asarray(self.truth.instances_at(frame, s))
        flat = ids.ravel()
        keep = flat >= 0
        out: dict[int, tuple[int, float, float, np.ndarray]] = {}
        if not keep.any():
            return out
        row, col = np.divmod(np.flatnonzero(keep), ids.shape[1])
        oid, inv, count = np.unique(flat[keep], return_inverse=True, return_counts=True)
        u = np.bincount(inv, weights=col) / count * s + 0.5  # centroid (pixel centres of the full image)
        v = np.bincount(inv, weights=row) / count * s + 0.5
        intr = frame.intrinsics
        R = np.asarray(frame.T_world_camera, dtype=float)[:3, :3]
        rays = np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones_like(u)], axis=-1) @ R.T
        full = count * s * s
        for k, i in enumerate(oid.tolist()):
            if full[k] >= self.config.min_pixels and self.truth.has(i):
                out[int(i)] = (int(full[k]), float(u[k]), float(count[k]) / flat.size, rays[k])
        return out

    def _draw(self, frame_key: tuple, oid: int, label: str) -> float:
        """A uniform draw of (seed, episode, frame, object, label): the same at every decision."""
        step = frame_key[0] if isinstance(frame_key[0], (int, np.integer)) else zlib.crc32(frame_key[1])
        seq = [self.config.seed, self._episode, int(step) & 0xFFFFFFFF, oid & 0xFFFFFFFF, zlib.crc32(label.encode())]
        return float(np.random.default_rng(seq).random())

    # --- E_t ------------------------------------------------------------------------------------------
    def sightings(self, frames, heading: float, labels) -> tuple[Sighting, ...]:
        """The sightings of ``labels`` (labels, or a task view: the landmark labels of all its
        sub-goals, :func:`instruction_labels`) in ``frames`` (E_t, oldest first) from an agent facing
        ``heading`` now; newest frame first, then by size (largest first)."""
        if hasattr(labels, "sub_goals"):
            labels = instruction_labels(labels)
        frames = tuple(frames or ())
        keys = [self._key(f) for f in frames]
        self._frames = {k: self._frames[k] for k in keys if k in self._frames}  # only what E_t holds
        if not self.config.enabled or not frames or not labels:
            return ()
        truth, c = self.truth, self.config
        cats = set(truth.categories)
        out: list[Sighting] = []
        for age, (frame, key) in enumerate(zip(reversed(frames), reversed(keys), strict=True)):
            if key not in self._frames:
                self._frames[key] = self._objects(frame)
            objects = self._frames[key]
            if not objects:
                continue
            seen: list[Sighting] = []
            for label in dict.fromkeys(str(x).lower() for x in labels):
                named = scene_category(cats, label) or label
                looks = set(LOOKALIKES.get(label, ())) | set(LOOKALIKES.get(named, ()))
                for oid, (_, _, size, ray) in objects.items():
                    cat = truth.category(oid)
                    if cat == named:
                        hit = self._draw(key, oid, label) >= c.miss_rate
                    elif cat in looks:
                        hit = self._draw(key, oid, label) < c.confusion_rate
                    else:
                        continue
                    if hit:
                        seen.append(Sighting(label, bearing_of(ray, heading), size, age))
            out += sorted(seen, key=lambda x: -x.size)
        return tuple(out)


def instruction_labels(task) -> tuple[str, ...]:
    """Every landmark label of a task view's sub-goals, in order, once each (lower case): what the
    maker asks the stand-in about (the instruction names them; the maker picks the ones it needs)."""
    return tuple(dict.fromkeys(str(lab).lower() for g in getattr(task, "sub_goals", ()) for lab in getattr(g, "landmarks", ())))


def bearing_of(ray_world, heading: float) -> float:
    """The bearing (rad, positive left) of a world-frame ray, on the floor plane, from ``heading``."""
    d = habitat_to_plane(np.asarray(ray_world, dtype=float))
    e = to_egocentric(d, np.zeros(2), heading)
    return float(np.arctan2(e[1], e[0]))


def frame_recognizer(maker, truth) -> FrameRecognizer | None:
    """The stand-in of one episode for ``maker`` (``None`` when the maker reads no sightings, or the
    ground truth renders no instance images at past poses: a log replay, where the rules see none)."""
    recognition = getattr(type(maker), "recognition", None)
    config = recognition(maker.config) if recognition is not None else None
    if config is None or truth is None or not truth.renders_instances:
        return None
    return FrameRecognizer(config, truth, truth.episode_id)
