"""``evaltool datasets build``: generate a benchmark's scenes and splits, deterministically, cached.

Output under ``<out_root>/<benchmark>/`` (default: :func:`evaltool.paths.datasets_root`, a user cache
directory or ``$EVALTOOL_DATASETS``; the checkout's Makefile uses its git-ignored ``datasets/build``)::

    scenes/scene_<seed>.glb, scene_<seed>.objects.json   (scene id gen/<benchmark>/scene_<seed>.glb)
    <split>/<split>.json.gz, <split>/<split>_gt.json.gz  (VLN-CE episodes + gt)
    <split>/build_report.json                            (counts, rejection reasons, timing, cache key)
    sizes/<size>/<split>/...                             (the split at another size, evaltool.datasets.sizes)

A split is rebuilt only when its cache key (manifest hash + generator version) differs from the one
in its report or a file is missing; ``force`` rebuilds anyway. Episodes are generated on the scene
as reloaded from its GLB, i.e. exactly what a simulator run later loads.
"""

from __future__ import annotations

import json
import time
from collections import Counter
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from evaltool.datasets.episodes import scene_episodes
from evaltool.datasets.instructions import WORDING_VERSION
from evaltool.datasets.manifest import BenchmarkManifest, SplitSpec, find_manifests
from evaltool.datasets.real import is_real_benchmark
from evaltool.datasets.sizes import DEFAULT_SIZE, check_size, sized_splits, split_folder
from evaltool.errors import ConfigError, DataError
from evaltool.io.files import write_atomic
from evaltool.io.jsonfiles import load_json, loads
from evaltool.io.outputs import check_output_dir
from evaltool.io.vlnce import write_episodes, write_gt
from evaltool.paths import PACKAGED_MANIFESTS, datasets_root
from evaltool.paths import manifest_dir as resolve_manifest_dir
from evaltool.scenes.export import export_scene
from evaltool.scenes.generator import GENERATOR_VERSION, GeneratorConfig, generate_scene
from evaltool.scenes.generator.layout import LayoutConfig
from evaltool.scenes.loaders import load_scene
from evaltool.sim import SIM_VERSION
from evaltool.sim.navigable import compute_navigable_map
from evaltool.sim.presets import get_preset

#: bump when the builder's output for an unchanged manifest changes
BUILDER_VERSION = 1
#: the benchmark manifests shipped with the package (evaltool/datasets/manifests/*.yaml)
DEFAULT_MANIFEST_DIR = PACKAGED_MANIFESTS
REPORT_NAME = "build_report.json"


@dataclass(frozen=True)
class SplitBuild:
    """Outcome of one split: where it is, whether it was rebuilt, its report."""

    benchmark: str
    split: str
    episodes_path: Path
    gt_path: Path
    built: bool
    report: dict[str, Any]


def scene_name(seed: int) -> str:
    return f"scene_{int(seed):05d}"


def scene_id_of(benchmark: str, seed: int) -> str:
    return f"gen/{benchmark}/{scene_name(seed)}.glb"


def cache_key(manifest: BenchmarkManifest, split: str, spec: SplitSpec | None = None) -> str:
    """The build cache key of ``split`` (``spec``: the split at a size); a split whose scenes or episodes
    per scene differ from the manifest's carries them (``val_unseen@1000-1100x13``), so that a run's
    dataset identity tells the sizes apart."""
    if spec is not None and spec != manifest.splits[split]:
        split = f"{split}@{spec.seeds[0]}-{spec.seeds[1]}x{spec.episodes_per_scene}"
    return f"{manifest.hash()}:{split}:gen{GENERATOR_VERSION}:b{BUILDER_VERSION}:sim{SIM_VERSION}:w{WORDING_VERSION}"


def _check_version(manifest: BenchmarkManifest) -> None:
    if manifest.generator_version != GENERATOR_VERSION:
        raise ConfigError(
            f"manifest is for generator version {manifest.generator_version}, this evaltool has {GENERATOR_VERSION}: "
            "update generator_version after checking the scenes",
            path=manifest.source,
        )


def read_build_report(path: Path) -> dict[str, Any]:
    """A split's ``build_report.json``; unreadable, invalid JSON or not a report is one DataError."""
    rep = load_json(path)
    if not isinstance(rep, dict) or not isinstance(rep.get("episodes"), int) or isinstance(rep.get("episodes"), bool):
        raise DataError("not a build report (expected an object with an integer 'episodes'); "
                        "rebuild the split with `evaltool datasets build --force`", path=path)
    return rep


def _read_sidecar_stamp(side: Path) -> Any:
    try:
        doc = loads(side.read_text())
    except (OSError, ValueError):
        return None  # unreadable: regenerate the scene (the builder wrote it)
    return doc.get("generator") if isinstance(doc, dict) else None


def ensure_scene(manifest: BenchmarkManifest, seed: int, scenes_dir: Path, *, force: bool = False):
    """The scene of ``seed``, generated and exported once, then loaded back from its GLB. A GLB there
    whose sidecar carries no generator stamp was not written by the builder: it is refused (never
    overwritten) unless ``force``."""
    sid = scene_id_of(manifest.name, seed)
    glb = scenes_dir / f"{scene_name(seed)}.glb"
    config = GeneratorConfig(layout=replace(LayoutConfig(), **manifest.layout))
    side = glb.with_name(f"{scene_name(seed)}.objects.json")
    stamp = {"generator": {"version": GENERATOR_VERSION, "seed": int(seed), "layout": manifest.layout}}
    found = _read_sidecar_stamp(side) if side.is_file() else None
    if glb.is_dir() or side.is_dir():
        raise ConfigError("is a folder where the build writes a scene file", path=glb if glb.is_dir() else side)
    if glb.exists() and found is None and not force:
        raise ConfigError(f"{glb.name} exists but was not written by `evaltool datasets build` (its sidecar "
                          f"{side.name} has no generator stamp); move it away or pass --force to replace it", path=glb)
    if not (glb.is_file() and found == stamp["generator"]):
        export_scene(generate_scene(seed, scene_id=sid, config=config), glb, extra=stamp)
    return load_scene(glb, scene_id=sid)


def build_split(manifest: BenchmarkManifest, spec: SplitSpec, out_root: Path, *, force: bool = False,
                size: str = DEFAULT_SIZE) -> SplitBuild:
    """Build (or reuse) one split; ``spec`` is the split at ``size`` (:func:`evaltool.datasets.sizes.sized_splits`)."""
    _check_version(manifest)
    bench_dir = out_root / manifest.name
    split_dir = split_folder(bench_dir, spec.name, size)
    ep_path, gt_path = split_dir / f"{spec.name}.json.gz", split_dir / f"{spec.name}_gt.json.gz"
    report_path = split_dir / REPORT_NAME
    key = cache_key(manifest, spec.name, spec)
    if not force and not report_path.is_file() and (ep_path.exists() or gt_path.exists()):
        raise ConfigError(f"{ep_path.name} / {gt_path.name} exist without a {REPORT_NAME}: not written by "
                          "`evaltool datasets build`; pass --force to replace them", path=split_dir)
    for p in (ep_path, gt_path, report_path):
        if p.is_dir():
            raise ConfigError("is a folder where the build writes a file", path=p)
    if not force and report_path.is_file() and ep_path.is_file() and gt_path.is_file():
        old = read_build_report(report_path)
        if old.get("cache_key") == key:
            return SplitBuild(manifest.name, spec.name, ep_path, gt_path, False, old)

    t0 = time.perf_counter()
    preset = get_preset(manifest.preset)
    episodes, gt = [], {}
    rejections: Counter = Counter()
    per_scene, candidates = [], 0
    for index, seed in enumerate(spec.scene_seeds):
        ts = time.perf_counter()
        scene = ensure_scene(manifest, seed, bench_dir / "scenes", force=force)
        navmap = compute_navigable_map(scene, preset.agent_radius, preset.agent_height)
        rng = np.random.default_rng(np.random.SeedSequence([int(seed), index, 0xE915]))
        got = scene_episodes(
            scene, navmap, spec, style=manifest.style, preset=preset, rng=rng,
            first_id=len(episodes) + 1, split=spec.name,
        )
        episodes += got.episodes
        gt.update(got.gt)
        rejections.update(got.rejections)
        candidates += got.candidates
        per_scene.append({"scene_id": scene.scene_id, "seed": int(seed), "episodes": len(got.episodes),
                          "candidates": got.candidates, "navigable_area_m2": round(navmap.area, 2),
                          "objects": len(scene.objects), "seconds": round(time.perf_counter() - ts, 2)})
    geo = np.array([e.info["geodesic_distance"] for e in episodes]) if episodes else np.zeros(0)
    subs = np.array([len(e.sub_instructions) for e in episodes]) if episodes else np.zeros(0)
    report = {
        "benchmark": manifest.name,
        "split": spec.name,
        "size": size,
        "cache_key": key,
        "manifest": manifest.source,
        "manifest_hash": manifest.hash(),
        "generator_version": GENERATOR_VERSION,
        "builder_version": BUILDER_VERSION,
        "style": manifest.style,
        "wording": spec.wording,
        "preset": manifest.preset,
        "scenes": len(spec.scene_seeds),
        "seeds": list(spec.seeds),
        "episodes": len(episodes),
        "episodes_requested": spec.episodes_per_scene * len(spec.scene_seeds),
        "candidates": candidates,
        "rejections": dict(sorted(rejections.items())),
        "geodesic_m": _stats(geo),
        "sub_instructions": _stats(subs),
        "per_scene": per_scene,
        "seconds": round(time.perf_counter() - t0, 2),
        "files": {"episodes": ep_path.name, "gt": gt_path.name, "scenes_root": str(bench_dir / "scenes")},
    }
    _write_split(ep_path, gt_path, report_path, episodes, gt, report)
    return SplitBuild(manifest.name, spec.name, ep_path, gt_path, True, report)


def _write_split(ep_path: Path, gt_path: Path, report_path: Path, episodes: list, gt: dict, report: dict) -> None:
    """The split's three files, the report last; a failure (a full disk) removes all three, so
    that the rerun builds the split again instead of finding files without a report."""
    import contextlib


    try:
        write_episodes(ep_path, episodes)
        write_gt(gt_path, gt)
        write_atomic(report_path, json.dumps(report, indent=1) + "\n")
    except BaseException:
        for p in (report_path, ep_path, gt_path):
            with contextlib.suppress(OSError):
                p.unlink()
        raise


def _stats(values: np.ndarray) -> dict[str, float]:
    if len(values) == 0:
        return {}
    return {"min": round(float(values.min()), 3), "mean": round(float(values.mean()), 3), "max": round(float(values.max()), 3)}


def build_datasets(
    *,
    benchmark: str | None = None,
    split: str | None = None,
    force: bool = False,
    manifest_dir: str | Path | None = None,
    out_root: str | Path | None = None,
    size: str = DEFAULT_SIZE,
) -> list[SplitBuild]:
    """Build every default split of every benchmark (or the one named) at ``size``
    (:mod:`evaltool.datasets.sizes`); returns what each did."""
    mdir = resolve_manifest_dir(manifest_dir)
    manifests = find_manifests(mdir)
    if not manifests:
        raise ConfigError("no benchmark manifests (*.yaml) found", path=mdir)
    if benchmark is not None and benchmark not in manifests:
        raise ConfigError(f"unknown benchmark {benchmark!r}; defined: {', '.join(manifests)}", path=mdir)
    if out_root is not None:  # an explicit --out: the output rule's own message for a file or an input
        check_output_dir(Path(out_root), inputs=[m.source for m in manifests.values()], what="--out")
    out = datasets_root(out_root, manifests=manifest_dir)
    check_output_dir(out, inputs=[m.source for m in manifests.values()], what="--out")
    results = []
    for name, manifest in manifests.items():
        if benchmark is not None and name != benchmark:
            continue
        if split is not None and split not in manifest.splits:
            if benchmark is not None:
                raise ConfigError(f"benchmark {name!r} has no split {split!r}; splits: {', '.join(manifest.splits)}", path=manifest.source)
            continue
        # the benchmark's folder (its name, a plain name) is no manifest: e.g. name `x.yaml` with --out = the manifests
        check_output_dir(out / name, inputs=[m.source for m in manifests.values()], what=f"benchmark {name!r} folder")
        for spec in sized_splits(manifest, size).values():
            if (split is None and spec.default) or spec.name == split:
                results.append(build_split(manifest, spec, out, force=force, size=size))
    if split is not None and not results:
        raise ConfigError(f"no benchmark has a split {split!r}")
    return results


def list_datasets(*, manifest_dir: str | Path | None = None, out_root: str | Path | None = None,
                  size: str | None = None) -> list[str]:
    """One line per benchmark split and size (``size``: only that one; ``None``: the default and every
    named size): seeds, episodes per scene, default flag, build state."""
    mdir = resolve_manifest_dir(manifest_dir)
    out = datasets_root(out_root, manifests=manifest_dir)
    lines = [f"manifests: {mdir}", f"datasets root: {out}"]
    manifests = find_manifests(mdir)
    if not manifests:
        raise ConfigError("no benchmark manifests (*.yaml) found", path=mdir)
    for name, m in manifests.items():
        lines.append(f"{name}: {m.description} (style {m.style}, preset {m.preset}, generator {m.generator_version})")
        sizes = [check_size(size, m)] if size is not None else [DEFAULT_SIZE, *m.sizes]
        specs = {s: sized_splits(m, s) for s in sizes}
        for split in m.splits:
            for s in sizes:
                spec = specs[s][split]
                if s == DEFAULT_SIZE:
                    head = f"  {split}:"
                elif size is None:  # under its split's line
                    head = f"    size {s}:"
                else:
                    head = f"  {split} (size {s}):"
                lines.append(
                    f"{head} seeds [{spec.seeds[0]}, {spec.seeds[1]}), {spec.episodes_per_scene} episodes/scene"
                    + (f", geodesic {spec.geodesic_range[0]:g}-{spec.geodesic_range[1]:g} m" if s == DEFAULT_SIZE else "")
                    + f"{'' if spec.default else ', not default'}: {_build_state(m, spec, split_folder(out / name, split, s))}"
                )
    return lines


def _build_state(manifest: BenchmarkManifest, spec: SplitSpec, split_dir: Path) -> str:
    report = split_dir / REPORT_NAME
    if not report.is_file():
        return "not built"
    rep = read_build_report(report)
    return f"built, {rep['episodes']} episodes" + ("" if rep.get("cache_key") == cache_key(manifest, spec.name, spec) else " (stale)")


def require_built(benchmark: str, split: str, root: Path, *, size: str = DEFAULT_SIZE,
                  manifest_dir: str | Path | None = None, out_flag: bool = False) -> None:
    """A ConfigError saying how to build ``benchmark``/``split`` at ``size`` unless its build report is
    under ``root`` (``out_flag``: the command names ``--out root``); an unknown benchmark or size is its own error."""
    if is_real_benchmark(benchmark):
        return
    mdir = resolve_manifest_dir(manifest_dir)
    manifest = find_manifests(mdir).get(benchmark)
    if manifest is None:
        raise ConfigError(f"unknown benchmark {benchmark!r}", path=mdir)
    check_size(size, manifest)
    if not (split_folder(root / benchmark, split, size) / REPORT_NAME).is_file():
        at = "" if size == DEFAULT_SIZE else f" at size {size}"
        raise ConfigError(f"split {benchmark}/{split}{at} is not built under {root}: build it with "
                          f"`evaltool datasets build --benchmark {benchmark} --split {split}"
                          f"{'' if size == DEFAULT_SIZE else ' --size ' + size}{' --out ' + str(root) if out_flag else ''}`"
                          " (or drop --no-build)")
