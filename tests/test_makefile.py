"""The Makefile's own settings: a bad scaling setting is one line and a failed make, before any work."""

import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.skipif(shutil.which("make") is None, reason="needs make")


def make(*args: str) -> subprocess.CompletedProcess:
    # a check that does not fire would start the work: the timeout makes that a failure, not a hang;
    # under `make test` the outer make's flags and variables stay out of it
    outer = ("MAKEFLAGS", "MFLAGS", "MAKELEVEL", "MAKEOVERRIDES")
    env = {k: v for k, v in os.environ.items() if k not in outer and not k.startswith("SCALING")}
    return subprocess.run(["make", "-s", "--no-print-directory", *args], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=120)


@pytest.mark.parametrize(
    ("setting", "says"),
    [
        ("SCALING_TABLES=nope", "SCALING_TABLES=nope: no table evaltool/ablate/tables/nope.yaml"),
        ("SCALING_TABLES=main nope", "no table evaltool/ablate/tables/nope.yaml"),
        ("SCALING_TABLES=", "SCALING_TABLES is empty"),
        ("SCALING_ROUNDS=0", "SCALING_ROUNDS=0: expected a positive integer"),
        ("SCALING_ROUNDS=two", "SCALING_ROUNDS=two: expected a positive integer"),
    ],
)
def test_a_bad_scaling_setting_is_one_line_before_any_work(setting, says):
    done = make("scaling-check", setting)
    assert done.returncode != 0
    mine = [line for line in done.stderr.splitlines() if not line.startswith("make")]
    assert len(mine) == 1 and says in mine[0], done.stderr


def test_the_suite_checks_its_scaling_settings_before_it_starts():
    done = make("ablations", "SCALING=1", "SCALING_TABLES=nope")
    assert done.returncode != 0
    assert "no table evaltool/ablate/tables/nope.yaml" in done.stderr
    assert "ablate" not in done.stdout  # the suite never started


@pytest.mark.parametrize("setting", ["SCALING_TABLES=all", "SCALING_TABLES=waypoints_oracle main", "SCALING_ROUNDS=3"])
def test_good_scaling_settings_pass_the_check(setting):
    done = make("scaling-check", setting)
    assert done.returncode == 0, done.stderr


def test_all_scaling_tables_are_the_suites_tables():
    done = make("-n", "ablations-scaling", "SCALING_TABLES=all", "SCALING=2")
    suite = make("-n", "ablations", "EPISODES=2")
    scaling_cmd = next(line for line in done.stdout.splitlines() if "ablate " in line)
    suite_cmd = next(line for line in suite.stdout.splitlines() if "ablate " in line)
    tables = [w for w in suite_cmd.split() if w.endswith(".yaml")]
    assert len(tables) >= 8 and [w for w in scaling_cmd.split() if w.endswith(".yaml")] == tables


def test_decisions_and_vlm_settings_become_set_overrides_into_their_own_out():
    """``make ablations DECISIONS=vlm VLM_*=...`` is ``evaltool ablate ... --set ...`` into reports/out-vlm
    (evaltool checks the values: a bad one is its one-line error); without them, no --set."""
    done = make("-n", "ablations", "TABLES=bev instruction_memory", "DECISIONS=vlm", "VLM_BASE_URL=http://127.0.0.1:9/v1",
                "VLM_MODEL=gpt-5", "VLM_API_KEY_ENV=MY_KEY")
    cmd = next(line for line in done.stdout.splitlines() if "ablate " in line).split()
    assert [w for w in cmd if w.endswith(".yaml")] == ["evaltool/ablate/tables/bev.yaml",
                                                        "evaltool/ablate/tables/instruction_memory.yaml"]
    sets = [cmd[i + 1] for i, w in enumerate(cmd) if w == "--set"]
    assert sets == ["decision_maker=vlm", "decision_maker_config.client.base_url=http://127.0.0.1:9/v1",
                    "decision_maker_config.client.model=gpt-5", "decision_maker_config.client.api_key_env=MY_KEY"]
    assert cmd[cmd.index("--out") + 1] == "reports/out-vlm"
    cached = make("-n", "ablations", "DECISIONS=vlm", "VLM_CACHE=/tmp/replies").stdout
    assert "--set decision_maker_config.client.cache_mode=replay-only --set decision_maker_config.client.cache_dir=/tmp/replies" in cached
    plain = next(line for line in make("-n", "ablations").stdout.splitlines() if "ablate " in line)
    assert "--set" not in plain and "--out reports/out " in plain + " "
