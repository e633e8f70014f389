import json

import pytest

from evaltool.ablate.summary import _main, scaling_report
from evaltool.errors import ConfigError


def _session(root, name, rate, jobs, episodes=40):
    d = root / name
    d.mkdir(parents=True)
    timing = {"seconds": episodes / rate, "episodes_run": episodes, "episodes_per_second": rate, "jobs": jobs}
    (d / "ablate.json").write_text(json.dumps({"timing": timing}))


def test_scaling_report_gives_each_rounds_ratio_and_the_ratio_of_the_best_rounds(tmp_path):
    for suffix, rates in (("", ((2.0, 3.0), (1.6, 3.4))), ("-t1", ((1.9, 3.6), (2.0, 3.5)))):
        for r, (one, two) in enumerate(rates, start=1):
            _session(tmp_path, f"jobs1{suffix}-{r}", one, 1)
            _session(tmp_path, f"jobs2{suffix}-{r}", two, 2)
    defaults, one_thread = scaling_report(str(tmp_path), 2).splitlines()
    assert "[defaults" in defaults and "best 2.000 episodes/s" in defaults and "best 3.400 episodes/s" in defaults
    assert "ratio 1.70x; per round 1.50x, 2.12x (2 rounds alternated, 40 episodes each" in defaults
    assert "[one ray-casting thread" in one_thread and "ratio 1.80x; per round 1.89x, 1.75x" in one_thread


def test_scaling_report_names_a_missing_session_and_refuses_bad_rounds(tmp_path, capsys):
    _session(tmp_path, "jobs1-1", 2.0, 1)
    with pytest.raises(ConfigError, match=r"jobs2-1/ablate.json: no session timing"):
        scaling_report(str(tmp_path), 1)
    with pytest.raises(ConfigError, match="expected a positive integer"):
        scaling_report(str(tmp_path), 0)
    assert _main([str(tmp_path), "x"]) == 2
    assert _main([str(tmp_path), "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(line.startswith("error: ") for line in err) and "jobs2-1" in err[1]
