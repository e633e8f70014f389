"""Benchmark sizes: how many scenes and episodes per scene each split of a benchmark has at a size.

A size is one of:

- ``default``: the splits as the manifest writes them (what ``make ablations`` uses);
- a name the manifest defines under ``sizes`` (the shipped manifests define ``large``), giving every
  split its ``scenes`` and ``episodes_per_scene``;
- ``SCENESxEPISODES`` (e.g. ``40x15``): every split with that many scenes and episodes per scene.

A split at a size keeps everything else of its manifest entry (geodesic range, sub-instructions, via
landmarks, wording, preset, layout) and takes its scenes from the first seed of its range onward:
seeds ``[first, first + scenes)``. Scene ``i`` of a split draws its episodes from the same random
stream at every size, so a sized split is drawn from the same generator and templates as the default
one. Its seeds must stay disjoint from every other split's, at the default size and at this one (the
held-out scenes stay held out).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from evaltool.errors import ConfigError
from evaltool.io.outputs import check_plain_name

if TYPE_CHECKING:
    from evaltool.datasets.manifest import BenchmarkManifest, SplitSpec

DEFAULT_SIZE = "default"
#: the folder of the datasets root's benchmark folder that holds the splits built at other sizes
SIZES_FOLDER = "sizes"
_CUSTOM = re.compile(r"([1-9][0-9]{0,5})x([1-9][0-9]{0,5})")
_SIZE_KEYS = {"scenes", "episodes_per_scene"}


@dataclass(frozen=True)
class SplitSize:
    """A split's scene count and episodes per scene at a size."""

    scenes: int
    episodes_per_scene: int


def _count(value: Any, *, name: str, path, record) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ConfigError(f"{name} must be an integer >= 1, got {value!r}", path=path, record=record)
    return value


def parse_sizes(raw: Any, splits: dict[str, SplitSpec], *, path=None) -> dict[str, dict[str, SplitSize]]:
    """The manifest's ``sizes`` mapping (``{name: {split: {scenes, episodes_per_scene}}}``), validated:
    every split of the manifest given, plain names, none called ``default`` or like ``40x15``."""
    if raw is None:
        return {}
    if not isinstance(raw, dict):
        raise ConfigError("sizes must be a mapping of size name -> {split: {scenes, episodes_per_scene}}", path=path)
    out: dict[str, dict[str, SplitSize]] = {}
    for name, per_split in raw.items():
        rec = f"size {name}"
        check_plain_name(name, key="size name", path=path, record=rec)  # a folder under sizes/
        if name == DEFAULT_SIZE or _CUSTOM.fullmatch(str(name)):
            raise ConfigError(f"size name {name!r} is reserved (default, SCENESxEPISODES): choose another name",
                              path=path, record=rec)
        if not isinstance(per_split, dict) or set(per_split) != set(splits):
            got = sorted(per_split) if isinstance(per_split, dict) else per_split
            raise ConfigError(f"expected an entry for each split {sorted(splits)}, got {got!r}", path=path, record=rec)
        sizes = {}
        for split, entry in per_split.items():
            where = f"{rec}, split {split}"
            if not isinstance(entry, dict) or set(entry) != _SIZE_KEYS:
                raise ConfigError(f"expected {{scenes, episodes_per_scene}}, got {entry!r}", path=path, record=where)
            sizes[split] = SplitSize(*(_count(entry[k], name=k, path=path, record=where)
                                       for k in ("scenes", "episodes_per_scene")))
        out[str(name)] = sizes
    return out


def size_names(manifest: BenchmarkManifest) -> list[str]:
    """The sizes a user can name for ``manifest`` (besides ``SCENESxEPISODES``)."""
    return [DEFAULT_SIZE, *manifest.sizes]


def check_size(size: Any, manifest: BenchmarkManifest) -> str:
    """``size`` when it is ``default``, ``SCENESxEPISODES`` or a size ``manifest`` defines."""
    if isinstance(size, str) and (size == DEFAULT_SIZE or _CUSTOM.fullmatch(size) or size in manifest.sizes):
        return size
    raise ConfigError(f"unknown size {size!r} of benchmark {manifest.name}: expected {', '.join(size_names(manifest))} "
                      "or SCENESxEPISODES (e.g. 40x15)", path=manifest.source)


def split_sizes(manifest: BenchmarkManifest, size: str) -> dict[str, SplitSize] | None:
    """Split -> its size at ``size`` (``None``: the default size)."""
    check_size(size, manifest)
    if size == DEFAULT_SIZE:
        return None
    if size in manifest.sizes:
        return manifest.sizes[size]
    scenes, per_scene = (int(g) for g in _CUSTOM.fullmatch(size).groups())
    return {name: SplitSize(scenes, per_scene) for name in manifest.splits}


def sized_splits(manifest: BenchmarkManifest, size: str = DEFAULT_SIZE) -> dict[str, SplitSpec]:
    """Every split of ``manifest`` at ``size``.

    Raises:
        ConfigError: an unknown size; a sized split whose seeds overlap another split's.
    """
    sizes = split_sizes(manifest, size)
    if sizes is None:
        return dict(manifest.splits)
    out = {}
    for name, spec in manifest.splits.items():
        s = sizes[name]
        out[name] = replace(spec, seeds=(spec.seeds[0], spec.seeds[0] + s.scenes), episodes_per_scene=s.episodes_per_scene)
    for name, spec in out.items():
        for other, theirs in manifest.splits.items():
            for at, seeds in ((DEFAULT_SIZE, theirs.seeds), (size, out[other].seeds)):
                if other != name and spec.seeds[0] < seeds[1] and seeds[0] < spec.seeds[1]:
                    raise ConfigError(
                        f"size {size}: split {name}'s seeds [{spec.seeds[0]}, {spec.seeds[1]}) overlap split {other}'s "
                        f"[{seeds[0]}, {seeds[1]}) at size {at}: held-out splits must use disjoint scenes; ask for "
                        f"fewer scenes", path=manifest.source)
    return out


def split_folder(bench_dir: Path, split: str, size: str = DEFAULT_SIZE) -> Path:
    """``<benchmark>/<split>`` at the default size, else ``<benchmark>/sizes/<size>/<split>`` (the
    scenes folder is shared: a seed is the same scene at every size)."""
    return bench_dir / split if size == DEFAULT_SIZE else bench_dir / SIZES_FOLDER / size / split


def split_label(benchmark: Any, split: Any, size: Any = None) -> str:
    """``benchmark/split``, with ``@size`` for a size other than the default."""
    return f"{benchmark}/{split}" + ("" if size in (None, DEFAULT_SIZE) else f"@{size}")
