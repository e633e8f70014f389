"""Shared pieces of the adversarial suite: small real inputs, the CLI in-process, the error contract.

Every case runs ``evaltool.cli.main.main([...])`` in-process and checks the contract of
docs/errors.md: exit status 2 and exactly one line on stderr naming the file (and the record), or
the exact correct result; and, for every case, that no file that existed before was changed and no
file appeared (``Unchanged``), unless the case is about a write that must happen.
"""

from __future__ import annotations

import copy
import gzip
import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from evaltool.cli.main import main

N_EPISODES = 6


@dataclass
class Real:
    """Six real R2R-CE Val-Unseen episodes, their gt entries and a gt-replaying agent's predictions."""

    episodes: dict[str, Any]
    gt: dict[str, Any]
    predictions: dict[str, Any]
    graphs: Path

    def copy(self) -> tuple[dict, dict, dict]:
        return copy.deepcopy(self.episodes), copy.deepcopy(self.gt), copy.deepcopy(self.predictions)


@pytest.fixture(scope="session")
def real(shared_data) -> Real:
    base = shared_data / "r2r_ce" / "val_unseen"
    eps = json.loads(gzip.open(base / "val_unseen.json.gz").read())
    gt = json.loads(gzip.open(base / "val_unseen_gt.json.gz").read())
    chosen = eps["episodes"][:N_EPISODES]
    g = {str(e["episode_id"]): gt[str(e["episode_id"])] for e in chosen}
    preds = {}
    for k, v in g.items():
        locs = v["locations"]
        # the gt path, cut short by a quarter for every other episode (so SR, SPL, nDTW vary)
        keep = locs if int(k) % 2 else locs[: max(2, 3 * len(locs) // 4)]
        preds[k] = [{"position": p, "heading": 0.0, "stop": i == len(keep) - 1} for i, p in enumerate(keep)]
    return Real({"episodes": chosen}, g, preds, shared_data / "mp3d_graphs")


@dataclass
class Files:
    episodes: Path
    gt: Path
    predictions: Path

    def score_args(self, *extra: str) -> list[str]:
        return ["score", "--episodes", str(self.episodes), "--gt", str(self.gt), "--predictions", str(self.predictions),
                "--bootstrap", "20", *extra]


def write_files(folder: Path, episodes: Any, gt: Any, predictions: Any) -> Files:
    folder.mkdir(parents=True, exist_ok=True)
    f = Files(folder / "val_unseen.json", folder / "val_unseen_gt.json", folder / "preds.json")
    for path, obj in ((f.episodes, episodes), (f.gt, gt), (f.predictions, predictions)):
        path.write_text(obj if isinstance(obj, str) else json.dumps(obj))
    return f


@pytest.fixture
def files(real, tmp_path) -> Files:
    """The real inputs written to this test's folder."""
    return write_files(tmp_path / "in", *real.copy())


def run_cli(capsys, *argv: str) -> tuple[int, str, str]:
    capsys.readouterr()
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def assert_error(code: int, err: str, *needles: str) -> str:
    """Exit 2, one line on stderr, no traceback, naming every needle (file, record, what)."""
    line = err.strip()
    assert code == 2, f"exit {code}, stderr {err!r}"
    assert line and "\n" not in line, f"not one line: {err!r}"
    assert "Traceback" not in line
    for n in needles:
        assert str(n) in line, f"{n!r} not in {line!r}"
    return line


class Unchanged:
    """Snapshot of every file under some folders; ``check()`` asserts none changed, none appeared or
    vanished (``allow``: paths expected to be written)."""

    def __init__(self, *roots: Path):
        self.roots = roots
        self.before = self._state()

    def _state(self) -> dict[Path, str]:
        out = {}
        for root in self.roots:
            for p in sorted(Path(root).rglob("*")) if Path(root).is_dir() else [Path(root)]:
                if p.is_file():
                    out[p] = hashlib.sha256(p.read_bytes()).hexdigest()
                elif p.is_dir():
                    out[p] = "dir"
        return out

    def check(self, *allow: Path) -> None:
        after = self._state()
        allowed = {Path(a) for a in allow}
        changed = {p for p in set(self.before) | set(after) if self.before.get(p) != after.get(p)} - allowed
        assert not changed, f"files changed, appeared or vanished: {sorted(map(str, changed))}"


@pytest.fixture
def run_folder(files, tmp_path, capsys):
    """A run folder holding the real score summary of the six episodes (summary.json = score --format json)."""
    code, out, err = run_cli(capsys, *files.score_args("--format", "json"))
    assert code == 0, err
    d = tmp_path / "runs" / "agent"
    d.mkdir(parents=True)
    (d / "summary.json").write_text(out)
    (d / "manifest.json").write_text(json.dumps({"kind": "evaltool.run", "stand_ins": ["gt replay"]}))
    return d
