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
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from evaltool.ablate.executors import EXECUTORS
from evaltool.ablate.outputs import check_reports, write_reports
from evaltool.ablate.overrides import apply_sets
from evaltool.ablate.progress import ProgressLine
from evaltool.ablate.suite import Missing, RunSpec, load_tables, resolve_table
from evaltool.ablate.work import RunWork, make_units
from evaltool.agent.policy import make_policy
from evaltool.datasets.builder import require_built
from evaltool.errors import ConfigError
from evaltool.io.outputs import check_output_dir
from evaltool.io.run_files import read_manifest
from evaltool.paths import datasets_root
from evaltool.reports.power import DISCORDANT, detect_episodes
from evaltool.runs.folder import RunFolder
from evaltool.runs.interrupts import checkpoint, critical, interruptible
from evaltool.runs.runner import load_split, run_identity
from evaltool.runs.session import CHECKOUT, RunSession, build_manifest, interrupted, start_process
from evaltool.runs.speed import SpeedConfig
from evaltool.sim.presets import get_preset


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
    progress: show the progress line on stderr (:mod:`evaltool.ablate.progress`).
    n_boot: bootstrap resamples of the reports (count).
    reports: write the reports after running.
    examples: with the reports, an example BEV strip of each table's default row (one episode rerun).
    base_set: ``policy_config`` overrides for every table's base (``--set``, :mod:`evaltool.ablate.overrides`).
    detect: a target SR difference (a fraction in (0, 1)): ``episodes`` becomes the fewest episodes at
        which the tables' exact McNemar test detects it with power 0.8 (:func:`evaltool.reports.power.
        episodes_to_detect`; every episode when a split has fewer, said at the end), replacing ``episodes``.
    discordant: the share of discordant pairs ``detect`` assumes (in (0, 1), at least ``detect``).
    speed: the session's speed settings (:class:`~evaltool.runs.speed.SpeedConfig`, overridden by the
        environment variables it names), the same for every run: they change no result.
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
    speed: SpeedConfig = field(default_factory=SpeedConfig)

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
    session: RunSession | None = None  # its run folder, once opened
    stale_from: str | None = None  # the commit of resumed rows made by other code

    @property
    def results(self) -> dict[str, dict[str, Any]]:
        """The rows of its finished episodes by id (none before the folder is opened)."""
        return {} if self.session is None else self.session.rows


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
    #: what the executor says it did (:attr:`RayExecutor.report <evaltool.ablate.executors.RayExecutor.report>`:
    #: the nodes and their units, the dead nodes, the retried units)
    executor_report: dict[str, Any] = field(default_factory=dict)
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
    root = Path(cfg.datasets_root) if cfg.datasets_root else CHECKOUT / "datasets" / "build"
    require_built(cfg.benchmark, cfg.split, root, size=cfg.size, manifest_dir=cfg.manifest_dir, out_flag=bool(cfg.datasets_root))


def plan(tables, options: AblateOptions, speed: SpeedConfig | None = None
         ) -> tuple[dict[str, list], dict[str, RunState], dict[tuple[str, str, str], str]]:
    """Resolve every cell and dedupe the runs: (cells by table, runs by config hash, cell -> run key);
    every run's config goes by ``speed`` (default: ``options.speed``), which is in no config hash."""
    speed = speed or options.speed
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
            cfg = replace(c.config, speed=speed)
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
                runs[key] = RunState(key, replace(c, config=cfg), [label], policy, build, root, all_eps, eps,
                                     get_preset(cfg.preset or build.report["preset"]), out)
            cell_run[(t.id, c.row, c.split.key)] = key
    return cells, runs, cell_run


def _open(st: RunState, options: AblateOptions) -> None:
    """The run's folder opened (resumed when it holds the same config) with its manifest written."""
    before = read_manifest(st.out) if st.out.is_dir() else None
    folder = RunFolder.open(st.out, config_hash=st.key, resume=True, overwrite=options.force)
    manifest = build_manifest(st.spec.config, st.policy, st.build, st.root, st.all_eps, st.episodes, st.preset)
    old_commit = ((before or {}).get("git") or {}).get("commit")
    if folder.resumed and old_commit and old_commit != manifest["git"]["commit"]:
        st.stale_from = old_commit  # rows made by other code: resumed, but said
        manifest["resumed_from_commit"] = old_commit
    manifest["ablation"] = {"rows": st.labels, "explicit_config": st.spec.explicit}
    st.session = RunSession(folder, manifest)


def _check_out(out: Path, tables, options: AblateOptions) -> None:
    """Before any work: ``out`` is no input (a table file, the datasets root) and its report files that
    no session wrote are not replaced without ``overwrite``."""
    inputs = [*(t.path for t in tables), datasets_root(options.datasets_root, manifests=options.manifest_dir)]
    check_output_dir(out, inputs=inputs, what="--out")
    if options.reports:
        check_reports(out, tables, overwrite=options.overwrite)


def run_ablations(table_paths: list[str | Path], options: AblateOptions | None = None) -> AblateResult:
    """Run every runnable row of the tables (resuming), write the run folders and the reports.
    SIGINT / SIGTERM: every unfinished run's manifest says ``interrupted``, the workers are stopped,
    and rerunning the same command resumes."""
    with interruptible():
        return _run_ablations(table_paths, options or AblateOptions())


def _prepare(table_paths: list[str | Path], options: AblateOptions) -> tuple[SpeedConfig, list, Path]:
    """What is checked before any worker starts or any file is written: (the session's speed settings,
    the tables with the base's ``--set`` applied, the output root)."""
    speed = start_process(options.speed)  # a bad override is one line before any work; the workers apply it
    out = Path(options.out)
    if out.exists() and not out.is_dir():
        raise ConfigError("--out exists and is not a folder: give a folder for run folders and reports", path=out)
    tables = apply_sets(load_tables(list(table_paths)), options.base_set or {})
    _check_out(out, tables, options)
    return speed, tables, out


def _run_ablations(table_paths: list[str | Path], options: AblateOptions) -> AblateResult:
    run_exec = EXECUTORS.get(options.executor)
    jobs = options.jobs or os.cpu_count() or 1
    speed, tables, out = _prepare(table_paths, options)
    t0 = time.perf_counter()
    # the executor checks --address now, before any work (the local one refuses it, Ray's must answer);
    # the local executor's workers start now: they import the loop and open3d while the parent plans
    with run_exec(jobs=jobs, address=options.address) as executor:
        cells, runs, cell_run = plan(tables, options, speed)
        with critical(hold=True):  # every folder opened and its manifest written, or a signal waits for the try
            for st in runs.values():
                _open(st, options)
        resumed = sum(len(st.results) for st in runs.values())
        progress = [0, 0, 0]  # episodes done, frames cast, frames from a worker's cache
        try:
            checkpoint()
            _run_pending(executor, runs, jobs, f"{os.getpid()}-{t0}", options.progress, progress)
            for st in runs.values():
                st.session.finish(st.spec.config, st.root, st.all_eps, summary_required=False)
        except BaseException as exc:
            _stop(runs, exc, f"{resumed + progress[0]} finished episodes kept under {out / 'runs'}: rerun the same "
                             "command to resume")
        finally:
            with critical(hold=True):  # every folder closed, a signal waiting until then
                for st in runs.values():
                    if st.session is not None:
                        st.session.manifest["executor"] = executor.about(st.key)
                        st.session.close()
    done, cast, cached = progress
    run_dirs = {cell: runs[key].out for cell, key in cell_run.items()}
    result = AblateResult(out, tables, cells, runs, run_dirs, cell_run, done, resumed, time.perf_counter() - t0, jobs,
                          options.executor, executor_report=executor.session_report(), frames_cast=cast, frames_cached=cached,
                          detect=None if options.detect is None else (options.detect, options.discordant, options.episodes))
    if options.reports:
        result.reports = write_reports(result, n_boot=options.n_boot, examples=options.examples)
    return result


def _run_pending(executor, runs: dict[str, RunState], jobs: int, session: str, show: bool, progress: list[int]) -> None:
    """Every pending (run, episode) through ``executor``, each result written to its run as it arrives;
    ``progress``: [episodes done, frames cast, frames from a cache], counted as they come."""
    pending = [(st.key, e) for st in runs.values() for e in st.episodes if e.episode_id not in st.results]
    works = {st.key: RunWork(st.spec.config, str(st.root), st.preset.name) for st in runs.values()}
    # as many units as the executor runs at once size them (a Ray cluster's CPUs: it joins the cluster now)
    units = make_units(pending, executor.workers(jobs) if pending else jobs)
    bar = ProgressLine(len(pending), where=executor.describe()) if show and pending else None
    try:
        for res in executor.run(session, works, units):
            progress[1] += res.frames[0]
            progress[2] += res.frames[1]
            runs[res.run].session.add(res.episode_id, res.trajectory, res.row)
            progress[0] += 1
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            with critical(hold=True):
                bar.close()


def _stop(runs: dict[str, RunState], exc: BaseException, kept: str):
    """Every unfinished run's manifest marked interrupted by ``exc``; raises the signal's
    :class:`~evaltool.runs.interrupts.Interrupted` (saying what was ``kept``) or ``exc`` itself."""
    stop = None
    for st in runs.values():
        if st.session is not None and st.session.running:
            stop = interrupted(st.session.manifest, exc, kept)
    if stop is not None:
        raise stop from None
    raise exc
