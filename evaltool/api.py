"""The Python API of ``import evaltool``: score files, load run folders, compare runs.

```python
import evaltool
result = evaltool.score_files("val_unseen.json.gz", "val_unseen_gt.json.gz", "preds.json")
result.metrics["spl"], result.ci95["spl"]
run = evaltool.load_run("runs/gen-r2r/val_unseen/<name>/<time>")
run.rows[0]["sr"]                      # per-episode records, as written to per_episode.jsonl
print(evaltool.compare([run, other], metrics=("sr", "spl")))
```

Each function is a thin layer over the library pieces the CLI calls (``evaltool.scoring``,
``evaltool.reports.run_table``, ``evaltool.runs.folder``), so a number from the API is the number the
matching command prints. Errors are :class:`evaltool.errors.EvaltoolError` subclasses with the same one-line
messages.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from evaltool import scoring
from evaltool.errors import ConfigError
from evaltool.io.run_files import read_manifest, read_per_episode
from evaltool.reports.run_table import RESULT_FILE, format_run_table
from evaltool.reports.run_table import load_run as load_row
from evaltool.reports.summary_file import read_summary
from evaltool.scoring import ScoreOptions


def score_files(episodes: str | Path, gt: str | Path | None, predictions: str | Path | Sequence[str | Path], *,
                prediction_format: str = "auto", **settings: Any):
    """Score VLN-CE prediction file(s) against an episode file and its gt file (``evaltool score``).

    ``settings`` are :class:`evaltool.scoring.ScoreOptions` fields (``distance``, ``dtw``, ``metrics``,
    ``success_distance``, ``subset``, ``n_boot``, ``seed``). Returns a
    :class:`evaltool.data.results.ScoreResult` (``metrics``, ``ci95``, ``per_episode``, ``notes``)."""
    known = {f.name for f in dataclasses.fields(ScoreOptions)}
    unknown = sorted(set(settings) - known)
    if unknown:
        raise ConfigError(f"unknown setting {unknown[0]!r}; valid: {', '.join(sorted(known))}")
    if "metrics" in settings:
        settings["metrics"] = tuple(settings["metrics"])
    paths = [predictions] if isinstance(predictions, (str, Path)) else list(predictions)
    return scoring.score_files(episodes, gt, paths, ScoreOptions(**settings), prediction_format=prediction_format)


@dataclass(frozen=True)
class Run:
    """A saved run folder: its manifest, its summary and its per-episode records."""

    path: Path
    manifest: dict[str, Any]
    summary: dict[str, Any]
    rows: list[dict[str, Any]]

    @property
    def metrics(self) -> dict[str, float | None]:
        """The run's aggregate metrics (rates as fractions, distances in metres)."""
        return dict(self.summary["metrics"])

    @property
    def stand_ins(self) -> tuple[str, ...]:
        """The stand-ins the run used (privileged or simulated components), from its manifest."""
        return tuple(self.manifest.get("stand_ins", ()))

    def column(self, metric: str) -> list[Any]:
        """One metric's per-episode values, in the order of ``rows`` (``None`` where a row lacks it)."""
        return [r.get(metric) for r in self.rows]


def load_run(run_dir: str | Path) -> Run:
    """A run folder written by ``evaltool run`` / ``ablate`` (``summary.json``, ``manifest.json``,
    ``per_episode.jsonl``), validated as ``evaltool report`` reads it."""
    d = Path(run_dir)
    load_row(d)  # the checks `report` makes: a summary exists and is valid
    return Run(d, read_manifest(d) or {}, read_summary(d / RESULT_FILE), read_per_episode(d))


def compare(runs: Sequence[Run | str | Path], metrics: Sequence[str] = ("sr", "spl", "ne", "osr"), *, fmt: str = "md",
            labels: Sequence[str] | None = None) -> str:
    """A comparison table of saved runs (``evaltool report``): ``fmt`` one of table, md, csv, tex.
    Runs whose metric definitions differ (DTW, distance, success distance) are refused."""
    if not runs:
        raise ConfigError("compare: give at least one run")
    rows = [load_row(r.path if isinstance(r, Run) else r) for r in runs]
    if labels is not None:
        if len(labels) != len(rows):
            raise ConfigError(f"compare: {len(labels)} labels for {len(rows)} runs")
        rows = [dataclasses.replace(row, name=str(name)) for row, name in zip(rows, labels, strict=True)]
    return format_run_table(rows, tuple(metrics), fmt)
