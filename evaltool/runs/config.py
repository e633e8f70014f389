"""The configuration of one ``evaltool run``: defaults < YAML file < command line.

Every field is documented with its unit; :func:`load_run_config` validates a YAML file against these
dataclasses (unknown keys and wrong types are :class:`ConfigError`s naming the file and the key).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from evaltool.agent.policy import POLICIES, make_policy
from evaltool.configs import build_dataclass
from evaltool.datasets.real import REAL_BENCHMARKS
from evaltool.errors import ConfigError, RegistryError
from evaltool.io.outputs import check_output_dir, check_plain_name
from evaltool.io.yamlfiles import load_yaml_mapping
from evaltool.paths import datasets_root
from evaltool.runs.speed import SpeedConfig
from evaltool.scoring import check_score_settings


@dataclass(frozen=True)
class RecordConfig:
    """``--record``: one episode log (MCAP) per episode under ``episodes/``.

    Attributes:
        enabled: write the logs (``--record``).
        observation_every: log the observation of every k-th step (steps; 1 = every step, 0 = none).
        bev_every: log the BEV render of every k-th decision (decisions; 0 = none).
        rgb: include RGB frames with the depth frames.
        depth_encoding: ``16UC1`` (uint16 mm) or ``32FC1`` (float32 m).
        compression: ``zstd`` or ``lz4``.
        truth: with each logged frame, write the privileged visibility truth (objects in view with pixel
            counts, the active sub-instruction's landmark ids) on ``/truth/*`` for replayed trigger P/R.
        truth_instances: with ``truth``, also the instance image itself (``/truth/instances``, 16UC1), so a
            replay can run the oracle segmenter and the visibility stand-in without a simulator.
    """

    enabled: bool = False
    observation_every: int = 1
    bev_every: int = 1
    rgb: bool = True
    depth_encoding: str = "16UC1"
    compression: str = "zstd"
    truth: bool = True
    truth_instances: bool = True

    def __post_init__(self):
        if self.observation_every < 0 or self.bev_every < 0:
            raise ConfigError(f"record: observation_every / bev_every must be >= 0 (0 = none), got {self}")
        if self.depth_encoding not in ("16UC1", "32FC1"):
            raise ConfigError(f"depth_encoding = {self.depth_encoding!r}: expected 16UC1 or 32FC1")
        if self.compression not in ("zstd", "lz4"):
            raise ConfigError(f"compression = {self.compression!r}: expected zstd or lz4")


@dataclass(frozen=True)
class NoiseConfig:
    """Seeded depth noise (``evaltool.sim.render.DepthNoise``); the seed comes from the run's seed.

    Attributes:
        sigma_base: constant standard deviation (m).
        sigma_quadratic: depth-squared part of the standard deviation (1/m).
        dropout: fraction of valid pixels set invalid (0-1).
    """

    sigma_base: float = 0.0
    sigma_quadratic: float = 0.0025
    dropout: float = 0.0

    def __post_init__(self):  # checked when the config loads, not per episode once the run started
        if self.sigma_base < 0 or self.sigma_quadratic < 0 or not 0.0 <= self.dropout <= 1.0:
            raise ConfigError(f"sigma_base and sigma_quadratic must be >= 0 and dropout in [0, 1], got "
                              f"sigma_base={self.sigma_base}, sigma_quadratic={self.sigma_quadratic}, dropout={self.dropout}")


@dataclass(frozen=True)
class RunConfig:
    """One closed-loop run of a policy over a benchmark split.

    Attributes:
        benchmark: benchmark manifest name (``datasets/<benchmark>.yaml``), e.g. ``gen-r2r``.
        split: split name, e.g. ``val_unseen``.
        policy: a name of ``evaltool.agent.policy.POLICIES``.
        policy_config: mapping validated against the policy's config dataclass (``None``: defaults).
        candidates: shorthand for ``policy_config.candidate_set`` (SparseNav policies only).
        limit: run only the first N selected episodes (``None``: all).
        episodes: run only these episode ids, in the split's order (empty: all).
        out: the run folder; ``None``: ``runs/<benchmark>/<split>/<policy>[-<candidates>]/<UTC time>``.
        overwrite: allow an ``out`` that already holds a run (its files are replaced).
        record: episode-log settings.
        preset: simulator preset name; ``None``: the benchmark manifest's preset.
        max_steps: step limit per episode (actions); ``None``: the preset's (500).
        seed: run seed; seeds the depth noise of each episode (with the episode id).
        depth_noise: depth noise settings; ``None``: clean depth.
        datasets_root: where built benchmarks live (built there when missing); ``None``:
            ``<manifest_dir>/build`` when ``manifest_dir`` is set, else ``$EVALTOOL_DATASETS``, else
            ``$XDG_CACHE_HOME/evaltool/datasets`` (:func:`evaltool.paths.datasets_root`).
        manifest_dir: where benchmark manifests live; ``None``: the ones shipped in the package.
        size: the generated benchmark's size (``default``, a size its manifest names such as ``large``,
            or ``SCENESxEPISODES``; :mod:`evaltool.datasets.sizes`), built when missing; part of the
            dataset's cache key, so runs at two sizes never share a run folder.
        success_distance: success threshold for scoring (m).
        bootstrap: bootstrap resamples for the summary's 95% intervals (count).
        scenes_dir: real benchmarks (``r2r-ce``, ``rxr-ce``) only: the root of your scans (habitat's
            ``scene_datasets`` folder or its ``mp3d/`` folder); see docs/real-scenes.md.
        episodes_dir: real benchmarks only: the folder holding ``<split>/<split>.json.gz`` and its gt
            file; ``None``: the shared data's ``r2r_ce`` / ``rxr_ce``.
        speed: how fast the run goes, never what it gives (sparse frames, the frame cache, casting
            threads, allocator tuning: :class:`~evaltool.runs.speed.SpeedConfig`); not part of the
            config hash, and overridden by the environment variables :mod:`evaltool.runs.speed` names.
    """

    benchmark: str = "gen-r2r"
    split: str = "val_unseen"
    policy: str = "reference"
    policy_config: Any = None
    candidates: str | None = None
    limit: int | None = None
    episodes: tuple[str, ...] = ()
    out: str | None = None
    overwrite: bool = False
    record: RecordConfig = field(default_factory=RecordConfig)
    preset: str | None = None
    max_steps: int | None = None
    seed: int = 0
    depth_noise: NoiseConfig | None = None
    datasets_root: str | None = None
    manifest_dir: str | None = None
    size: str = "default"
    success_distance: float = 3.0
    bootstrap: int = 1000
    scenes_dir: str | None = None
    episodes_dir: str | None = None
    speed: SpeedConfig = field(default_factory=SpeedConfig)

    def __post_init__(self):
        if not isinstance(self.speed, SpeedConfig):
            raise ConfigError(f"speed = {self.speed!r}: expected a mapping of speed settings")
        if self.limit is not None and self.limit < 1:
            raise ConfigError(f"limit = {self.limit}: expected >= 1 episodes")
        if self.max_steps is not None and self.max_steps < 1:
            raise ConfigError(f"max_steps = {self.max_steps}: expected >= 1 actions")
        check_score_settings(self.success_distance, self.bootstrap, self.seed, prefix="")
        if self.benchmark not in REAL_BENCHMARKS and (self.scenes_dir or self.episodes_dir):
            raise ConfigError(f"scenes_dir / episodes_dir are for the real benchmarks ({', '.join(REAL_BENCHMARKS)}); "
                              f"benchmark {self.benchmark!r} builds its own scenes")
        if self.benchmark in REAL_BENCHMARKS and self.size != "default":
            raise ConfigError(f"size = {self.size!r}: sizes are for the generated benchmarks; {self.benchmark} is "
                              "its VLN-CE files as they are")

    def policy_mapping(self) -> Any:
        """``policy_config`` with ``candidates`` folded in as ``candidate_set``."""
        if self.candidates is None:
            return self.policy_config
        if self.policy_config is not None and not isinstance(self.policy_config, Mapping):
            raise ConfigError("candidates: policy_config must be a mapping to take a candidate_set")
        return {**(self.policy_config or {}), "candidate_set": self.candidates}


def _read_yaml(path: Path) -> dict[str, Any]:
    return load_yaml_mapping(path, "the run config")


def load_run_config(path: str | Path | None = None, overrides: Mapping[str, Any] | None = None) -> RunConfig:
    """Defaults < the YAML file at ``path`` < ``overrides`` (e.g. the command line; ``None`` values
    are ignored, a ``record`` mapping merges into the file's)."""
    cfg = RunConfig()
    if path is not None:
        cfg = build_dataclass(RunConfig, _episode_ids(_read_yaml(Path(path)), path=path), path=path)
    given = _episode_ids({k: v for k, v in (overrides or {}).items() if v is not None}, where="--episodes")
    cfg = build_dataclass(RunConfig, given, base=cfg)
    _check_policy_config(cfg, path, given)
    for key in ("benchmark", "split"):  # folder names of the datasets root and of the default run folder
        from_file = key not in given and path is not None
        check_plain_name(getattr(cfg, key), key=key if from_file else f"--{key}", path=path if from_file else None)
    if cfg.out is not None:  # a run folder: never an existing file, never an input (the config, the data)
        where = "--out" if "out" in given else "out"
        inputs = [path, cfg.scenes_dir, cfg.episodes_dir, datasets_root(cfg.datasets_root, manifests=cfg.manifest_dir)]
        try:
            check_output_dir(cfg.out, inputs=inputs, what=where)
        except ConfigError as exc:
            if "out" in given or path is None:
                raise
            raise ConfigError(f"out = {cfg.out!r}: {exc.message}", path=path) from None
    return cfg


def _check_policy_config(cfg: RunConfig, path: str | Path | None, given: Mapping[str, Any]) -> None:
    """The policy name and its ``policy_config`` checked now, so that an error names the config file
    where the value came from it (the runner builds the policy from the same mapping later)."""
    try:
        POLICIES.get(cfg.policy)
    except RegistryError as exc:
        where = "--policy" if "policy" in given or path is None else "policy"
        raise ConfigError(f"{where}: {exc.message}", path=None if where == "--policy" else path) from None
    if path is None or "candidates" in given or "policy_config" in given:
        return  # no file to name: the runner checks the command line's values as it builds the policy
    cls = POLICIES.get(cfg.policy)
    mapping = cfg.policy_mapping()
    if mapping is not None and not isinstance(mapping, cls.Config):
        try:  # the policy itself: its components' configs (e.g. a VLM client's key and cache folder) too
            make_policy(cfg.policy, mapping, path=path)
        except ConfigError as exc:
            if exc.path is not None:
                raise
            raise ConfigError(exc.message, path=path, record=exc.record) from None


def _episode_ids(doc: dict[str, Any], *, path: str | Path | None = None, where: str = "episodes") -> dict[str, Any]:
    """``episodes`` as a list of id strings: ``"1,2"`` and YAML integers are accepted; a given but
    empty list selects nothing, and is refused (leaving the key out runs every episode)."""
    ids = doc.get("episodes")
    if isinstance(ids, str):
        ids = [e.strip() for e in ids.split(",") if e.strip()]
    if "episodes" in doc and isinstance(ids, (list, tuple)) and not ids:
        raise ConfigError(f"{where}: an empty list selects no episode; leave it out to run every episode", path=path)
    if isinstance(ids, (list, tuple)):
        doc = {**doc, "episodes": [str(e) if isinstance(e, int) and not isinstance(e, bool) else e for e in ids]}
    return doc
