"""The metric registry is the one source of a metric's facts: its label, aggregation and what it needs.
A metric's ``needs`` are checked when it is computed (a missing input is a clear error, as habitat-lab
checks its measures' dependencies); the perception metrics of a run's rows are registered beside the
scorer's but refused by the scorer with the reason."""

from __future__ import annotations

import numpy as np
import pytest

from evaltool.errors import ConfigError, MetricError
from evaltool.metrics.context import MetricContext
from evaltool.metrics.distance import EuclideanDistance
from evaltool.metrics.registry import METRICS, MetricSpec, metric_label, scorer_metrics
from evaltool.reports.episode_values import aggregate, row_value
from evaltool.scoring import ScoreOptions, score
from tests.adversarial.conftest import assert_error, run_cli
from tests.factories import make_episode, make_trajectory


def _ctx() -> MetricContext:
    eps = [make_episode("1"), make_episode("2")]
    trajs = [make_trajectory("1", [(0, 0, 0), (1, 0, 0)]), make_trajectory("2", [(0, 0, 0)])]
    return MetricContext(eps, trajs, EuclideanDistance())


def _add(monkeypatch, name: str, fn, needs: tuple[str, ...] = ()) -> None:
    monkeypatch.setitem(METRICS._items, name, MetricSpec(name, fn, "m", False, needs=needs, label=name))


def test_every_metric_is_registered_once_with_its_label_and_aggregation():
    rows = {"trigger_precision", "trigger_recall", "loc_error", "segmentation_calls", "encoder_passes", "decoder_passes"}
    assert rows <= set(METRICS.names()) and not rows & set(scorer_metrics())
    assert {"sr", "spl", "ne", "ndtw", "sdtw", "d0", "dtw"} <= set(scorer_metrics())
    assert [metric_label(m) for m in ("sr", "oracle_ne", "ndtw", "trigger_precision", "loc_error")] == \
        ["SR", "oracle NE", "nDTW", "trig. P", "loc. err"]
    assert METRICS.get("trigger_recall").aggregation == "ratio" and METRICS.get("trigger_recall").is_rate
    assert METRICS.get("sr").aggregation == "mean"
    # the declared aggregation is the one a table applies: a ratio of sums, not a mean of ratios
    rows_ = [{"perception": {"correct_triggers": 1, "triggers": 1}}, {"perception": {"correct_triggers": 1, "triggers": 3}}]
    assert aggregate(rows_, "trigger_precision", n_boot=20)[0] == pytest.approx(2 / 4)
    assert row_value({"status": "ok"}, "segmentation_calls") == 0.0 and row_value({"status": "ok"}, "loc_error") is None


def test_a_metric_reads_what_it_declares(monkeypatch):
    _add(monkeypatch, "ne_twice", lambda ctx: 2 * ctx.value("ne"), needs=("ne",))
    ctx = _ctx()
    np.testing.assert_allclose(ctx.value("ne_twice"), 2 * ctx.value("ne"))


@pytest.mark.bad_input("scoring", "library")
def test_a_metric_whose_needs_are_not_registered_is_a_clear_error(monkeypatch):
    _add(monkeypatch, "spl_v2", lambda ctx: ctx.value("sr") * ctx.value("d1"), needs=("sr", "d1"))
    with pytest.raises(MetricError, match=r"metric 'spl_v2' needs 'd1', not a registered metric \(registered: .*d0"):
        _ctx().value("spl_v2")


@pytest.mark.bad_input("scoring", "library")
def test_a_metric_reading_an_undeclared_metric_is_a_clear_error(monkeypatch):
    _add(monkeypatch, "sneaky", lambda ctx: ctx.value("ne") + ctx.value("pl"), needs=("ne",))
    ctx = _ctx()
    with pytest.raises(MetricError, match="metric 'sneaky' reads 'pl' without declaring it in its needs"):
        ctx.value("sneaky")
    np.testing.assert_allclose(ctx.value("pl"), [1.0, 0.0])  # the context is still usable


@pytest.mark.bad_input("scoring", "library")
def test_the_scorer_refuses_a_metric_of_the_rows():
    eps, trajs = [make_episode("1")], {"1": make_trajectory("1", [(0, 0, 0)])}
    with pytest.raises(ConfigError, match="metric 'trigger_precision' is read from a run's per-episode rows"):
        score(eps, trajs, ScoreOptions(metrics=("sr", "trigger_precision"), n_boot=10))


@pytest.mark.bad_input("names", "report")
def test_a_run_table_naming_a_row_metric_is_one_line(capsys, tmp_path):
    from tests.reports.test_run_table import _run_folder

    run = _run_folder(tmp_path, "a", [5, 5, 1, 1])
    code, _, err = run_cli(capsys, "report", run, "--metrics", "sr,loc_error")
    assert_error(code, err, "metric 'loc_error' is read from a run's per-episode rows", "the scorer's metrics: cls, d0")


@pytest.mark.bad_input("names", "library")
def test_a_metric_spec_states_a_known_aggregation():
    with pytest.raises(ValueError, match="aggregation 'median' is not one of mean, ratio"):
        MetricSpec("x", None, "m", False, aggregation="median")
    with pytest.raises(ValueError, match="goes with aggregation 'ratio' only"):
        MetricSpec("x", None, "m", False, aggregation="ratio")
