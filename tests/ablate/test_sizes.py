"""evaltool ablate --size: the tables run on the split at that size (built first, every episode unless
--episodes), in run folders of their own; the default size's run beside it is another run."""

from __future__ import annotations

import json
import shutil

from evaltool.cli.main import main
from tests.ablate.conftest import write_table

TABLE = """\
table: tiny
title: Tiny table
base: {policy: reference}
splits: [{benchmark: test-two, split: val_unseen, metrics: [sr, spl, ne]}]
default: ref
rows:
  - {name: ref}
"""


def _manifests(out):
    return {json.loads(p.read_text())["dataset"]["size"]: json.loads(p.read_text())
            for p in (out / "runs" / "test-two.val_unseen").glob("*/manifest.json")}


def test_ablate_at_a_size_runs_the_sized_split_in_its_own_folder(tmp_path, two_bench, capsys):
    mdir, built = two_bench
    root = tmp_path / "build"
    shutil.copytree(built, root)
    table = write_table(tmp_path / "t.yaml", TABLE)
    argv = ["ablate", str(table), "--out", str(tmp_path / "o"), "--manifest-dir", str(mdir), "--datasets-root", str(root),
            "--quiet", "--no-examples", "--bootstrap", "10"]
    assert main([*argv, "--size", "1x2"]) == 0, capsys.readouterr().err
    assert (root / "test-two" / "sizes" / "1x2" / "val_unseen" / "build_report.json").is_file()
    sized = _manifests(tmp_path / "o")["1x2"]
    assert sized["dataset"]["episodes_in_split"] == 2 and sized["dataset"]["episodes_selected"] == 2  # every episode
    assert ":val_unseen@1000-1001x2:" in sized["dataset"]["cache_key"]
    rows = (tmp_path / "o" / "runs" / "test-two.val_unseen" / sized["config_hash"][:12] / "per_episode.jsonl").read_text()
    assert main([*argv, "--episodes", "2"]) == 0, capsys.readouterr().err
    both = _manifests(tmp_path / "o")
    assert set(both) == {"1x2", "default"} and both["default"]["config_hash"] != sized["config_hash"]
    assert both["default"]["dataset"]["episodes_in_split"] == 6
    assert (tmp_path / "o" / "runs" / "test-two.val_unseen" / sized["config_hash"][:12] / "per_episode.jsonl").read_text() == rows
