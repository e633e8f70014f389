"""Benchmark manifests (``datasets/<benchmark>.yaml``): which scenes and episodes a build makes.

A manifest names the benchmark, the generator version it was written for, the simulator preset
(agent size and turn angle of the navigable map and the gt follower), the instruction style, the
generator's layout overrides, and one entry per split: its scene seed range (``[first, last)``,
disjoint across the benchmark's splits), episodes per scene, geodesic range, sub-instruction range,
via-landmark range and whether ``evaltool datasets build`` makes it by default; optionally named
``sizes`` (scenes and episodes per scene of every split, :mod:`evaltool.datasets.sizes`).
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from evaltool.configs import build_dataclass
from evaltool.datasets.instructions import TEMPLATE_BANKS
from evaltool.datasets.sizes import parse_sizes, sized_splits
from evaltool.errors import ConfigError
from evaltool.io.outputs import check_plain_name
from evaltool.io.yamlfiles import load_yaml
from evaltool.scenes.generator.layout import LayoutConfig

STYLES = ("r2r", "rxr")


@dataclass(frozen=True)
class SplitSpec:
    """One split.

    Attributes:
        name: e.g. ``val_unseen``.
        seeds: (first, last) scene seeds, last excluded; one scene per seed.
        episodes_per_scene: episodes kept per scene (fewer when too many candidates are rejected).
        geodesic_range: (min, max) start-to-goal geodesic distance (m).
        sub_instructions: (min, max) sub-instructions per episode.
        via_landmarks: (min, max) landmarks the route must pass through before the goal.
        default: built by ``evaltool datasets build`` without ``--split``.
        max_attempts_per_episode: candidate routes tried per kept episode before the scene gives up.
        wording: the instruction template bank, ``dev`` or ``heldout`` (phrasings, verbs and relation
            words ``dev`` never uses; the ``test`` splits use it).
    """

    name: str
    seeds: tuple[int, int]
    episodes_per_scene: int
    geodesic_range: tuple[float, float]
    sub_instructions: tuple[int, int]
    via_landmarks: tuple[int, int] = (0, 0)
    default: bool = True
    max_attempts_per_episode: int = 30
    wording: str = "dev"

    @property
    def scene_seeds(self) -> list[int]:
        return list(range(self.seeds[0], self.seeds[1]))


@dataclass(frozen=True)
class BenchmarkManifest:
    """A benchmark definition.

    Attributes:
        name: benchmark name (the folder under ``datasets/build``, the middle of ``gen/<name>/...``).
        generator_version: :data:`evaltool.scenes.generator.GENERATOR_VERSION` it was written for.
        style: instruction style, ``r2r`` (short, category names) or ``rxr`` (longer, colours, sides).
        preset: simulator preset name (``r2r`` or ``rxr``) for the navigable map and the gt follower.
        layout: overrides of :class:`evaltool.scenes.generator.layout.LayoutConfig` fields.
        splits: split name -> spec (the default size).
        sizes: size name -> split name -> :class:`~evaltool.datasets.sizes.SplitSize` (not part of
            :meth:`hash`: a split at a size has its own cache key, :func:`evaltool.datasets.builder.cache_key`).
        description: one line for ``evaltool datasets list``.
        source: the manifest file.
    """

    name: str
    generator_version: str
    style: str
    preset: str
    splits: dict[str, SplitSpec]
    layout: dict[str, Any] = field(default_factory=dict)
    description: str = ""
    source: str | None = None
    sizes: dict[str, dict[str, Any]] = field(default_factory=dict)

    def hash(self) -> str:
        """sha256 of the manifest's content but its sizes (the build cache key, with the generator version)."""
        doc = asdict(self)
        doc.pop("source", None)
        doc.pop("sizes", None)
        return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()


def _number(value, kind, *, path, record, name):
    """``value`` as ``kind`` (int: integers only; float: finite numbers), never a boolean or a string."""
    ok = not isinstance(value, bool) and (isinstance(value, int) if kind is int else isinstance(value, (int, float)))
    if not ok or (kind is float and not math.isfinite(value)):
        what = "an integer" if kind is int else "a finite number"
        raise ConfigError(f"{name} must be {what}, got {value!r}", path=path, record=record)
    return kind(value)


def _pair(value, kind, *, path, record, name):
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise ConfigError(f"{name} must be a pair [min, max], got {value!r}", path=path, record=record)
    lo, hi = (_number(v, kind, path=path, record=record, name=f"{name} entry") for v in value)
    if lo > hi:
        raise ConfigError(f"{name}: min {lo} > max {hi}", path=path, record=record)
    return lo, hi


def _flag(value, *, path, record, name):
    if not isinstance(value, bool):
        raise ConfigError(f"{name} must be true or false, got {value!r}", path=path, record=record)
    return value


def _word(value, *, path, record):
    if not isinstance(value, str):
        raise ConfigError(f"wording must be a template-bank name, got {value!r}", path=path, record=record)
    return value


_SPLIT_KEYS = {"seeds", "episodes_per_scene", "geodesic_range", "sub_instructions", "via_landmarks", "default",
               "max_attempts_per_episode", "wording"}
_TOP_KEYS = {"name", "generator_version", "style", "preset", "splits", "layout", "description", "sizes"}


def parse_manifest(doc: Any, *, path: str | Path | None = None) -> BenchmarkManifest:
    """Validate a manifest document (a YAML mapping)."""
    if not isinstance(doc, dict):
        raise ConfigError("manifest must be a mapping", path=path)
    unknown = set(doc) - _TOP_KEYS
    if unknown:
        raise ConfigError(f"unknown manifest keys {sorted(unknown)}; valid: {sorted(_TOP_KEYS)}", path=path)
    for key in ("name", "generator_version", "style", "preset", "splits"):
        if key not in doc:
            raise ConfigError(f"missing manifest key {key!r}", path=path)
    for key in ("name", "generator_version", "preset", "description"):
        if key in doc and not isinstance(doc[key], str) and not (key == "generator_version" and isinstance(doc[key], (int, float))
                                                                 and not isinstance(doc[key], bool)):
            raise ConfigError(f"{key} must be text, got {doc[key]!r}", path=path)
    check_plain_name(doc["name"], key="name", path=path)  # the benchmark's folder under the datasets root
    if doc["style"] not in STYLES:
        raise ConfigError(f"style must be one of {STYLES}, got {doc['style']!r}", path=path)
    if not isinstance(doc["splits"], dict) or not doc["splits"]:
        raise ConfigError("splits must be a non-empty mapping", path=path)
    splits: dict[str, SplitSpec] = {}
    for name, raw in doc["splits"].items():
        spec = _parse_split(name, raw, path=path)
        _check_disjoint(spec, splits.values(), path=path)
        splits[spec.name] = spec
    layout = _parse_layout(doc.get("layout") or {}, path=path)
    manifest = BenchmarkManifest(
        name=str(doc["name"]),
        generator_version=str(doc["generator_version"]),
        style=str(doc["style"]),
        preset=str(doc["preset"]),
        splits=splits,
        layout=dict(layout),
        description=str(doc.get("description", "")),
        source=None if path is None else str(path),
        sizes=parse_sizes(doc.get("sizes"), splits, path=path),
    )
    for size in manifest.sizes:
        sized_splits(manifest, size)  # a named size's seeds overlap no other split's
    return manifest


def _parse_split(name: Any, raw: Any, *, path: str | Path | None) -> SplitSpec:
    """One split of the manifest, its keys, types and ranges checked."""
    rec = f"split {name}"
    check_plain_name(name, key="split name", path=path, record=rec)  # the split's folder
    if not isinstance(raw, dict):
        raise ConfigError("split must be a mapping", path=path, record=rec)
    bad = set(raw) - _SPLIT_KEYS
    if bad:
        raise ConfigError(f"unknown split keys {sorted(bad)}; valid: {sorted(_SPLIT_KEYS)}", path=path, record=rec)
    for key in ("seeds", "episodes_per_scene", "geodesic_range", "sub_instructions"):
        if key not in raw:
            raise ConfigError(f"missing split key {key!r}", path=path, record=rec)
    seeds = _pair(raw["seeds"], int, path=path, record=rec, name="seeds")
    if seeds[1] <= seeds[0]:
        raise ConfigError(f"seeds [{seeds[0]}, {seeds[1]}) is empty", path=path, record=rec)
    spec = SplitSpec(
        name=str(name),
        seeds=seeds,
        episodes_per_scene=_number(raw["episodes_per_scene"], int, path=path, record=rec, name="episodes_per_scene"),
        geodesic_range=_pair(raw["geodesic_range"], float, path=path, record=rec, name="geodesic_range"),
        sub_instructions=_pair(raw["sub_instructions"], int, path=path, record=rec, name="sub_instructions"),
        via_landmarks=_pair(raw.get("via_landmarks", [0, 0]), int, path=path, record=rec, name="via_landmarks"),
        default=_flag(raw.get("default", True), path=path, record=rec, name="default"),
        max_attempts_per_episode=_number(raw.get("max_attempts_per_episode", 30), int, path=path, record=rec,
                                         name="max_attempts_per_episode"),
        wording=_word(raw.get("wording", "dev"), path=path, record=rec),
    )
    if spec.wording not in TEMPLATE_BANKS:
        raise ConfigError(f"wording {spec.wording!r}: expected one of {', '.join(TEMPLATE_BANKS)}", path=path, record=rec)
    if spec.episodes_per_scene < 1 or spec.sub_instructions[0] < 1:
        raise ConfigError("episodes_per_scene and sub_instructions must be >= 1", path=path, record=rec)
    if spec.max_attempts_per_episode < 1 or spec.geodesic_range[0] < 0 or spec.via_landmarks[0] < 0:
        raise ConfigError("max_attempts_per_episode must be >= 1, geodesic_range and via_landmarks >= 0",
                          path=path, record=rec)
    return spec


def _check_disjoint(spec: SplitSpec, others, *, path: str | Path | None) -> None:
    """Held-out splits use disjoint scenes: ``spec``'s seed range overlaps no earlier split's."""
    for other in others:
        if spec.seeds[0] < other.seeds[1] and other.seeds[0] < spec.seeds[1]:
            raise ConfigError(
                f"seed range {list(spec.seeds)} overlaps split {other.name}'s {list(other.seeds)}: held-out "
                "splits must use disjoint scenes",
                path=path,
                record=f"split {spec.name}",
            )


def _parse_layout(layout: Any, *, path: str | Path | None) -> dict[str, Any]:
    """The manifest's ``layout`` (LayoutConfig fields), checked before any scene is generated."""
    if not isinstance(layout, dict):
        raise ConfigError("layout must be a mapping of LayoutConfig fields", path=path)
    bad = set(layout) - set(LayoutConfig.__dataclass_fields__)
    if bad:
        raise ConfigError(f"unknown layout fields {sorted(bad)}", path=path)
    build_dataclass(LayoutConfig, layout, path=path, where="layout")  # types and ranges
    return layout


def load_manifest(path: str | Path) -> BenchmarkManifest:
    """Read and validate ``datasets/<benchmark>.yaml``."""
    path = Path(path)
    return parse_manifest(load_yaml(path, "manifest"), path=path)


def find_manifests(directory: str | Path) -> dict[str, BenchmarkManifest]:
    """Benchmark name -> manifest of every ``*.yaml`` in ``directory`` (sorted by name)."""
    out: dict[str, BenchmarkManifest] = {}
    for p in sorted(Path(directory).glob("*.yaml")):
        m = load_manifest(p)
        if m.name in out:
            raise ConfigError(f"benchmark {m.name!r} defined twice (also in {out[m.name].source})", path=p)
        out[m.name] = m
    return out
