"""``run_ablations(tables, options)``: every row of the given tables as resumable runs, then the reports.

1. Each table's (row, split) cells are resolved (:mod:`evaltool.ablate.suite`); cells that cannot run
   yet are MISSING with the reason.
2. Identical configs (same ``config_hash``) run once, in ``<out>/runs/<benchmark>.<split>/<hash12>/``,
   whichever tables share them.
3. Each run folder is resumed (:class:`~evaltool.runs.folder.RunFolder`): finished episodes are skipped;
   a folder of another config is refused unless ``force``.
4. The pending (run, episode) pairs are grouped by scene into units and run by the executor; the
   parent writes each result as it arrives, then finalizes each run (rows in split order, summary).
5. The reports (:mod:`evaltool.ablate.outputs`) are written under ``<out>/tables/`` from the rows.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from evaltool.ablate.overrides import apply_sets
from evaltool.ablate.suite import Missing, RunSpec, load_tables, resolve_table
from evaltool.ablate.work import RunWork, make_units
from evaltool.errors import ConfigError
from evaltool.reports.power import DISCORDANT, detect_episodes


@dataclass(frozen=True)
class AblateOptions:
    """Attributes:
    out: the output root (run folders under ``runs/``, reports under ``tables/``).
    episodes: episodes per split (the first N in split order); ``None``: every episode.
    jobs: worker processes (count); ``None``: the machine's core count.
    executor: ``local`` or ``ray``.
    address: a Ray cluster address (``HOST:PORT``), ``None``: a local Ray instance.
    force: start over in a run folder that holds another config's run.
    overwrite: replace report files under ``out`` that no ablation session wrote.
    datasets_root, manifest_dir: where benchmarks are built / defined (``None``: the checkout's).
    size: the benchmarks' size (:mod:`evaltool.datasets.sizes`; ``default``: as the manifests write them).
    build: build a missing split (else a missing split is an error saying how to build it).
    progress: show a progress bar on stderr.
    n_boot: bootstrap resamples of the reports (count).
    reports: write the reports after running.
    examples: with the reports, an example BEV strip of each table's default row (one episode rerun).
    base_set: ``policy_config`` overrides for every table's base (``--set``, :mod:`evaltool.ablate.overrides`).
    detect: a target SR difference (a fraction in (0, 1)): ``episodes`` becomes the fewest episodes at
        which the tables' exact McNemar test detects it with power 0.8 (:func:`evaltool.reports.power.
        episodes_to_detect`; every episode when a split has fewer, said at the end), replacing ``episodes``.
    discordant: the share of discordant pairs ``detect`` assumes (in (0, 1), at least ``detect``).
    """

    out: str = "reports/out"
    episodes: int | None = 100
    jobs: int | None = None
    executor: str = "local"
    address: str | None = None
    force: bool = False
    overwrite: bool = False
    datasets_root: str | None = None
    manifest_dir: str | None = None
    size: str = "default"
    build: bool = True
    progress: bool = True
    n_boot: int = 2000
    reports: bool = True
    examples: bool = True
    base_set: dict[str, Any] | None = None
    detect: float | None = None
    discordant: float = DISCORDANT

    def __post_init__(self):
        if self.detect is not None:
            object.__setattr__(self, "episodes", detect_episodes(self.detect, self.discordant))
        if self.episodes is not None and (isinstance(self.episodes, bool) or self.episodes < 1):
            raise ConfigError(f"episodes = {self.episodes!r}: expected a count >= 1 or all")
        if self.jobs is not None and self.jobs < 1:
            raise ConfigError(f"jobs = {self.jobs!r}: expected >= 1 worker processes")
        if self.n_boot < 1 or self.n_boot > 100_000:
            raise ConfigError(f"n_boot = {self.n_boot!r}: expected 1-100000 resamples")


@dataclass
class RunState:
    """One unique run of the session."""

    key: str
    spec: RunSpec
    labels: list[str]
    policy: Any
    build: Any
    root: Path
    all_eps: list
    episodes: list
    preset: Any
    out: Path
    folder: Any = None
    manifest: dict[str, Any] = field(default_factory=dict)
    results: dict[str, dict[str, Any]] = field(default_factory=dict)
    stale_from: str | None = None  # the commit of resumed rows made by other code


@dataclass
class AblateResult:
    """What a session did: runs (by key), cells per table, timing, where the reports are."""

    out: Path
    tables: list[Any]
    cells: dict[str, list[RunSpec | Missing]]
    runs: dict[str, RunState]
    run_dirs: dict[tuple[str, str, str], Path]  # (table, row, split key) -> run folder
    cell_runs: dict[tuple[str, str, str], str]  # (table, row, split key) -> run key
    episodes_run: int
    episodes_resumed: int
    seconds: float
    jobs: int
    executor: str
    reports: list[Path] = field(default_factory=list)
    #: the sparse frames of the episodes run: cast, and taken from a worker's frame cache
    frames_cast: int = 0
    frames_cached: int = 0
    #: the SR power of each table's rows against its default (table id -> (row, split, RowPower)), with the reports
    power: dict[str, list] = field(default_factory=dict)
    #: ``--detect``: (target SR difference, assumed discordant share, episodes asked per split or None)
    detect: tuple[float, float, int | None] | None = None

    @property
    def episodes_per_second(self) -> float:
        return self.episodes_run / self.seconds if self.seconds > 0 else 0.0


def _split_loader(options: AblateOptions):
    from evaltool.runs.runner import load_split

    cache: dict[tuple, Any] = {}

    def load(cfg):
        key = (cfg.benchmark, cfg.split, cfg.datasets_root, cfg.manifest_dir, cfg.limit, cfg.size)
        if key not in cache:
            if not options.build:
                _require_built(cfg)
            cache[key] = load_split(cfg)
        return cache[key]

    return load


def _require_built(cfg) -> None:
    from evaltool.datasets.builder import require_built
    from evaltool.runs.runner import CHECKOUT

    root = Path(cfg.datasets_root) if cfg.datasets_root else CHECKOUT / "datasets" / "build"
    require_built(cfg.benchmark, cfg.split, root, size=cfg.size, manifest_dir=cfg.manifest_dir, out_flag=bool(cfg.datasets_root))


def plan(tables, options: AblateOptions) -> tuple[dict[str, list], dict[str, RunState], dict[tuple[str, str, str], str]]:
    """Resolve every cell and dedupe the runs: (cells by table, runs by config hash, cell -> run key)."""
    from evaltool.agent.policy import make_policy
    from evaltool.runs.runner import run_identity
    from evaltool.sim.presets import get_preset

    load = _split_loader(options)
    cells: dict[str, list] = {}
    runs: dict[str, RunState] = {}
    cell_run: dict[tuple[str, str, str], str] = {}
    for t in tables:
        resolved = resolve_table(t, datasets_root=options.datasets_root, manifest_dir=options.manifest_dir,
                                 limit=options.episodes, size=options.size)
        cells[t.id] = resolved.cells
        for c in resolved.cells:
            if isinstance(c, Missing):
                continue
            cfg = c.config
            if cfg.record.enabled:
                raise ConfigError("record: episode logs are not written by ablation runs (use evaltool run --record)",
                                  path=t.path, record=c.row)
            policy = make_policy(cfg.policy, cfg.policy_mapping())
            build, all_eps, eps, root = load(cfg)
            _, key = run_identity(cfg, policy, build)
            label = f"{t.id}/{c.row}"
            if key in runs:
                runs[key].labels.append(label)
            else:
                out = Path(options.out) / "runs" / f"{cfg.benchmark}.{cfg.split}" / key[:12]
                runs[key] = RunState(key, c, [label], policy, build, root, all_eps, eps,
                                     get_preset(cfg.preset or build.report["preset"]), out)
            cell_run[(t.id, c.row, c.split.key)] = key
    return cells, runs, cell_run


def _open(st: RunState, options: AblateOptions) -> None:
    from evaltool.runs.folder import RunFolder, read_manifest
    from evaltool.runs.runner import build_manifest

    before = read_manifest(st.out) if st.out.is_dir() else None
    st.folder = RunFolder.open(st.out, config_hash=st.key, resume=True, overwrite=options.force)
    st.results = dict(st.folder.resumed)
    st.manifest = build_manifest(st.spec.config, st.policy, st.build, st.root, st.all_eps, st.episodes, st.preset)
    old_commit = ((before or {}).get("git") or {}).get("commit")
    if st.results and old_commit and old_commit != st.manifest["git"]["commit"]:
        st.stale_from = old_commit  # rows made by other code: resumed, but said
        st.manifest["resumed_from_commit"] = old_commit
    st.manifest["ablation"] = {"rows": st.labels, "explicit_config": st.spec.explicit}
    _count(st)
    st.folder.write_manifest(st.manifest)


def _count(st: RunState) -> None:
    from evaltool.runs.runner import count_rows

    count_rows(st.manifest, st.results.values())


def _finalize(st: RunState) -> None:
    from evaltool.reports.score_format import format_json
    from evaltool.runs.folder import PER_EPISODE
    from evaltool.runs.recording import with_perception
    from evaltool.runs.runner import summarize

    order = [e.episode_id for e in st.all_eps]
    st.folder.reorder(st.results.values(), order)
    selected = [e for e in st.all_eps if e.episode_id in st.results]
    try:
        summary = summarize(st.spec.config, st.root, selected, st.folder.trajectories(), st.manifest)
        st.folder.write_summary(with_perception(format_json(summary), st.folder.root / PER_EPISODE,
                                                n_boot=st.spec.config.bootstrap))
    except ConfigError as exc:  # no episode started: the rows (with their errors) are the record
        st.manifest["summary_error"] = exc.message
    st.manifest["status"] = "complete"
    st.manifest["dataset"]["episodes_selected"] = len(selected)


def _check_out(out: Path, tables, options: AblateOptions) -> None:
    """Before any work: ``out`` is no input (a table file, the datasets root) and its report files that
    no session wrote are not replaced without ``overwrite``."""
    from evaltool.ablate.outputs import check_reports
    from evaltool.io.outputs import check_output_dir
    from evaltool.paths import datasets_root

    inputs = [*(t.path for t in tables), datasets_root(options.datasets_root, manifests=options.manifest_dir)]
    check_output_dir(out, inputs=inputs, what="--out")
    if options.reports:
        check_reports(out, tables, overwrite=options.overwrite)


def run_ablations(table_paths: list[str | Path], options: AblateOptions | None = None) -> AblateResult:
    """Run every runnable row of the tables (resuming), write the run folders and the reports.
    SIGINT / SIGTERM: every unfinished run's manifest says ``interrupted``, the workers are stopped,
    and rerunning the same command resumes."""
    from evaltool.runs.interrupts import interruptible

    with interruptible():
        return _run_ablations(table_paths, options)


def _run_ablations(table_paths: list[str | Path], options: AblateOptions | None) -> AblateResult:
    from evaltool.ablate.executors import EXECUTORS
    from evaltool.frame_cache import cache_bytes
    from evaltool.runs.allocator import keep_freed_memory
    from evaltool.runs.interrupts import checkpoint, critical
    from evaltool.runs.runner import _now, interrupted
    from evaltool.sim.raycast import cast_threads

    options = options or AblateOptions()
    cast_threads()  # a bad $EVALTOOL_CAST_THREADS is one line before any work, not an error per episode
    cache_bytes()  # likewise a bad $EVALTOOL_FRAME_CACHE_MB
    keep_freed_memory()  # likewise a bad $EVALTOOL_MALLOC_TUNING; the spawned workers apply it themselves
    run_exec = EXECUTORS.get(options.executor)
    jobs = options.jobs or os.cpu_count() or 1
    out = Path(options.out)
    if out.exists() and not out.is_dir():
        raise ConfigError("--out exists and is not a folder: give a folder for run folders and reports", path=out)
    tables = apply_sets(load_tables(list(table_paths)), options.base_set or {})
    _check_out(out, tables, options)  # before any worker starts or any file is written
    t0 = time.perf_counter()
    # the executor checks --address now, before any work (the local one refuses it, Ray's must answer);
    # the local executor's workers start now: they import the loop and open3d while the parent plans
    with run_exec(jobs=jobs, address=options.address) as executor:
        cells, runs, cell_run = plan(tables, options)
        with critical(hold=True):  # every folder opened and its manifest written, or a signal waits for the try
            for st in runs.values():
                _open(st, options)
        resumed = sum(len(st.results) for st in runs.values())
        pending = [(st.key, e) for st in runs.values() for e in st.episodes if e.episode_id not in st.results]
        units = make_units(pending, jobs)
        works = {st.key: RunWork(st.spec.config, str(st.root), st.preset.name) for st in runs.values()}
        bar = None
        if options.progress and pending:
            from tqdm import tqdm

            bar = tqdm(total=len(pending), unit="ep", desc="ablate", dynamic_ncols=True, smoothing=0.1)
        done = 0
        frames = [0, 0]
        try:
            checkpoint()
            for res in executor.run(f"{os.getpid()}-{t0}", works, units):
                st = runs[res.run]
                frames[0] += res.frames[0]
                frames[1] += res.frames[1]
                with critical():  # the episode wholly on disk (prediction, row, counts) or not at all
                    if res.trajectory is not None:
                        st.folder.add_prediction(res.episode_id, res.trajectory)
                    st.folder.add_row(res.row)
                    st.results[res.episode_id] = res.row
                    _count(st)
                    st.folder.write_manifest(st.manifest)
                done += 1
                if bar is not None:
                    bar.set_postfix_str(f"{done / max(time.perf_counter() - t0, 1e-9):.3f} ep/s", refresh=False)
                    bar.update(1)
            for st in runs.values():
                with critical():
                    _finalize(st)
        except BaseException as exc:
            stop = None
            kept = (f"{resumed + done} finished episodes kept under {out / 'runs'}: rerun the same command to resume")
            for st in runs.values():
                if st.manifest.get("status") == "running":
                    stop = interrupted(st.manifest, exc, kept)
            if stop is not None:
                raise stop from None
            raise
        finally:
            with critical(hold=True):
                if bar is not None:
                    bar.close()
                for st in runs.values():
                    if st.folder is not None:
                        st.manifest["end_time"] = _now()
                        st.folder.write_manifest(st.manifest)
                        st.folder.close()
    seconds = time.perf_counter() - t0
    run_dirs = {cell: runs[key].out for cell, key in cell_run.items()}
    result = AblateResult(Path(options.out), tables, cells, runs, run_dirs, cell_run, done, resumed, seconds, jobs,
                          options.executor, frames_cast=frames[0], frames_cached=frames[1],
                          detect=None if options.detect is None else (options.detect, options.discordant, options.episodes))
    if options.reports:
        from evaltool.ablate.outputs import write_reports

        result.reports = write_reports(result, n_boot=options.n_boot, examples=options.examples)
    return result
