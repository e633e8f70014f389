"""The base install, for real: a fresh venv, a non-editable ``pip install`` of the checkout (no extras).

From a folder outside the checkout it scores the shared real R2R-CE data, lists the packaged benchmarks,
and a simulator command answers with the one-line install hint (exit status 2). pip uses the machine's
index settings (the package mirror and wheel cache), like any user install.
"""

import json
import os
import subprocess
import venv
from pathlib import Path

import pytest

from tests.factories import write_gt_replay

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_base_install_scores_real_data_outside_the_checkout(tmp_path, shared_data):
    env_dir = tmp_path / "venv"
    venv.create(env_dir, with_pip=True)
    py = env_dir / "bin" / "python"
    pip = subprocess.run([str(py), "-m", "pip", "install", "-q", str(ROOT)], capture_output=True, text=True, timeout=600)
    assert pip.returncode == 0, pip.stderr[-3000:]
    listed = subprocess.run([str(py), "-m", "pip", "list", "--format", "json"], capture_output=True, text=True, check=True)
    installed = {p["name"].lower() for p in json.loads(listed.stdout)}
    assert {"vln-evaltool", "numpy", "pyyaml", "tqdm"} <= installed and "evaltool" not in installed
    assert not installed & {"open3d-cpu", "trimesh", "opencv-python-headless", "mcap", "torch", "ray", "networkx", "protobuf"}

    work = tmp_path / "elsewhere"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if not k.startswith(("EVALTOOL_", "PYTHON", "VIRTUAL_ENV"))}
    env["XDG_CACHE_HOME"] = str(tmp_path / "cache")
    exe = str(env_dir / "bin" / "evaltool")

    def cli(*args):
        return subprocess.run([exe, *args], cwd=work, env=env, capture_output=True, text=True, timeout=300)

    # the installed package, not the checkout, answers
    where = subprocess.run([str(py), "-c", "import evaltool; print(evaltool.__file__)"], cwd=work, env=env,
                           capture_output=True, text=True, check=True).stdout.strip()
    assert str(env_dir) in where and str(ROOT) not in where

    base = shared_data / "r2r_ce" / "val_unseen"
    write_gt_replay(base / "val_unseen_gt.json.gz", work / "pred.json", 100)
    r = cli("score", "--episodes", str(base / "val_unseen.json.gz"), "--gt", str(base / "val_unseen_gt.json.gz"),
            "--predictions", "pred.json", "--subset", "--format", "json", "--bootstrap", "50")
    assert r.returncode == 0, r.stderr
    result = json.loads(r.stdout)
    assert result["episodes"] == 100 and result["metrics"]["sr"] == 1.0 and result["metrics"]["ndtw"] == pytest.approx(1.0)

    r = cli("datasets", "list")
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[0].startswith("manifests: ") and str(env_dir) in lines[0]
    assert lines[1] == f"datasets root: {tmp_path / 'cache' / 'evaltool' / 'datasets'}"
    assert any(line.startswith("gen-r2r: ") for line in lines) and any(line.startswith("gen-rxr: ") for line in lines)

    r = cli("run", "--limit", "1")
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.strip().splitlines() == [r.stderr.strip()]
    assert r.stderr.strip().startswith("evaltool run: error: evaltool run needs the [sim] extra")
    assert r.stderr.strip().endswith("pip install 'vln-evaltool[sim]'")
    r = cli("inspect", str(shared_data / "logs" / "nav2_turtlebot.mcap"))
    assert r.returncode == 2 and r.stderr.strip().endswith("pip install 'vln-evaltool[logs]'")
    assert not (work / "runs").exists() and not (tmp_path / "cache").exists()
