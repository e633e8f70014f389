"""The wheel, as a lab installs it: built from the checkout, installed by its name (``vln-evaltool``) with
the ``[sim,reports]`` extras into a fresh venv, and run from a folder outside the checkout: the packaged
tables are listed and one runs by name, and ``score`` scores real R2R-CE data. pip uses the machine's index
settings (the package mirror and wheel cache), like any user install.
"""

import json
import os
import subprocess
import sys
import venv
import zipfile
from pathlib import Path

import pytest

from tests.factories import write_gt_replay

ROOT = Path(__file__).resolve().parents[1]


def _wheel(out: Path) -> Path:
    done = subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation", "-w", str(out),
                           str(ROOT)], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    (wheel,) = out.glob("vln_evaltool-*.whl")
    return wheel


@pytest.mark.slow
def test_the_wheel_installs_by_our_name_and_runs_the_documented_commands(tmp_path, shared_data):
    wheel = _wheel(tmp_path / "dist")
    names = set(zipfile.ZipFile(wheel).namelist())
    for packaged in ("evaltool/ablate/tables/semantic.yaml", "evaltool/ablate/tables/bases/sparsenav.yaml",
                     "evaltool/ablate/tables/paper_waypoints.yaml", "evaltool/datasets/manifests/gen-r2r.yaml",
                     "evaltool/agent/vlm/prompts/decision.yaml"):
        assert packaged in names, packaged

    env_dir = tmp_path / "venv"
    venv.create(env_dir, with_pip=True)
    py = env_dir / "bin" / "python"
    pip = subprocess.run([str(py), "-m", "pip", "install", "-q", f"vln-evaltool[sim,reports] @ {wheel.as_uri()}"],
                         capture_output=True, text=True, timeout=900)
    assert pip.returncode == 0, pip.stderr[-3000:]
    shown = subprocess.run([str(py), "-m", "pip", "show", "vln-evaltool"], capture_output=True, text=True, check=True)
    assert "Name: vln-evaltool" in shown.stdout

    work = tmp_path / "elsewhere"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if not k.startswith(("EVALTOOL_", "PYTHON", "VIRTUAL_ENV"))}
    env["XDG_CACHE_HOME"] = str(tmp_path / "cache")
    exe = str(env_dir / "bin" / "evaltool")

    def cli(*args, timeout=600):
        return subprocess.run([exe, *args], cwd=work, env=env, capture_output=True, text=True, timeout=timeout)

    listed = cli("ablate", "--list")
    assert listed.returncode == 0, listed.stderr
    rows = dict(line.split(maxsplit=1) for line in listed.stdout.splitlines())
    assert {"main", "semantic", "waypoints", "grounding", "instruction_memory", "trigger", "bev", "waypoints_oracle"} == set(rows)
    assert str(env_dir) in rows["semantic"] and str(ROOT) not in listed.stdout

    base = shared_data / "r2r_ce" / "val_unseen"
    write_gt_replay(base / "val_unseen_gt.json.gz", work / "pred.json", 20)
    scored = cli("score", "--episodes", str(base / "val_unseen.json.gz"), "--gt", str(base / "val_unseen_gt.json.gz"),
                 "--predictions", "pred.json", "--subset", "--format", "json", "--bootstrap", "20")
    assert scored.returncode == 0, scored.stderr
    result = json.loads(scored.stdout)
    assert result["episodes"] == 20 and result["metrics"]["sr"] == 1.0

    table = cli("ablate", "waypoints_oracle", "--episodes", "1", "--jobs", "1", "--quiet", "--no-examples", "--out", "out")
    assert table.returncode == 0, table.stderr[-3000:]
    assert "waypoints_oracle: 4 of 4 rows run" in table.stdout
    md = (work / "out" / "tables" / "waypoints_oracle.md").read_text()
    for row in ("frontier+front+sides", "local", "frontier"):
        assert f"| {row} " in md
    assert (tmp_path / "cache" / "evaltool" / "datasets").is_dir()  # built where a pip user's cache is
