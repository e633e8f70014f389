"""``evaltool ablate --detect``: the episode count for a target SR difference, capped by the split,
and the power lines at the end of the session; bad values are one line, exit 2, nothing written."""

from __future__ import annotations

import pytest

from evaltool.ablate.runner import AblateOptions
from evaltool.cli.ablate_cmd import DISCORDANT
from evaltool.reports import power
from tests.ablate.conftest import write_table
from tests.adversarial.conftest import Unchanged, assert_error, run_cli

#: two reference-policy rows: fast, and the short step limit fails some episodes the default solves
TABLE = """\
table: refs
title: Reference rows
base: {policy: reference}
splits: [{benchmark: test-two, split: val_unseen, metrics: [sr, spl]}]
default: ref
rows:
  - {name: ref}
  - {name: short, run: {max_steps: 25}}
"""


def _argv(two_bench, table, out, *extra):
    mdir, root = two_bench
    return ["ablate", str(table), "--out", str(out), "--manifest-dir", str(mdir), "--datasets-root", str(root),
            "--quiet", "--no-examples", "--bootstrap", "50", "--jobs", "1", *extra]


def test_the_cli_default_is_the_library_assumption():
    assert DISCORDANT == power.DISCORDANT


def test_detect_chooses_the_episode_count():
    n = power.episodes_to_detect(0.04, power.DISCORDANT)
    assert AblateOptions(detect=0.04).episodes == n and 1400 < n < 1700
    assert AblateOptions(detect=0.1, discordant=0.2).episodes == power.episodes_to_detect(0.1, 0.2)


def test_detect_is_capped_by_the_split_and_every_table_states_its_power(capsys, tmp_path, two_bench):
    table = write_table(tmp_path / "refs.yaml", TABLE)
    code, out, err = run_cli(capsys, *_argv(two_bench, table, tmp_path / "out", "--detect", "0.3", "--discordant", "0.5"))
    assert code == 0, err
    n = power.episodes_to_detect(0.3, 0.5)
    assert n > 6
    assert (f"--detect 0.3 (discordant share 0.5 assumed, --discordant): {n:,} episodes per split detect an SR "
            "difference of 30.0 points with power 0.8; capped by the split size: test-two/val_unseen has 6 episodes "
            "(minimum detectable there: none reachable)") in out
    assert "SR power against each table's default (exact McNemar, alpha 0.05 two-sided, power 0.8" in out
    assert "  refs: minimum detectable SR difference" in out and "at n=6 over 1 rows" in out
    md = (tmp_path / "out" / "tables" / "refs.md").read_text()
    assert "**Power**: SR power against the default (ref)" in md and "- short (test-two/val_unseen): n=6, b=0, c=6, ψ=1.00 observed: minimum detectable SR difference ±92.7 points" in md


@pytest.mark.bad_input("inputs", "ablate")
@pytest.mark.parametrize("extra, says", [
    (["--detect", "0"], "detect = 0.0: expected an SR difference in (0, 1)"),
    (["--detect", "-0.04"], "detect = -0.04: expected an SR difference in (0, 1)"),
    (["--detect", "1"], "detect = 1.0: expected an SR difference in (0, 1)"),
    (["--detect", "nan"], "detect = nan: expected an SR difference in (0, 1)"),
    (["--detect", "inf"], "detect = inf: expected an SR difference in (0, 1)"),
    (["--detect", "0.04", "--discordant", "0"], "discordant = 0.0: expected a share of discordant pairs in (0, 1)"),
    (["--detect", "0.04", "--discordant", "1"], "discordant = 1.0: expected a share of discordant pairs in (0, 1)"),
    (["--detect", "0.04", "--discordant", "nan"], "discordant = nan: expected a share of discordant pairs"),
    (["--detect", "0.4", "--discordant", "0.3"], "detect = 0.4 exceeds discordant = 0.3"),
    (["--detect", "0.04", "--episodes", "50"], "give --detect or --episodes, not both"),
    (["--detect", "0.04", "--episodes", "all"], "give --detect or --episodes, not both"),
    (["--discordant", "0.3"], "--discordant is the assumption of --detect: give --detect too"),
])
def test_bad_detect_values_are_one_line_before_anything_runs(capsys, tmp_path, two_bench, extra, says):
    table = write_table(tmp_path / "refs.yaml", TABLE)
    before = Unchanged(tmp_path, two_bench[1])
    code, _, err = run_cli(capsys, *_argv(two_bench, table, tmp_path / "out", *extra))
    assert_error(code, err, says)
    before.check()
