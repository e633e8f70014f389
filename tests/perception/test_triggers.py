"""Triggers: the sub-instruction-aware cooldown, periodic, visibility; config checks."""

from __future__ import annotations

import pytest

from evaltool.errors import ConfigError
from evaltool.perception.triggers import TRIGGERS, SubinstructionConfig, TriggerInput


def _run(trigger, judged_seq, query=("sofa",), reliable=False, unreliable_at=()):
    fired = []
    for i, seen in enumerate(judged_seq):
        f, _ = trigger.decide(TriggerInput(i, query, {q: seen for q in query}, {q: reliable for q in query}))
        fired.append(f)
        if f:
            trigger.feedback(unreliable=i in unreliable_at)
    return fired


def test_subinstruction_fires_when_the_landmark_enters_view_then_cools_down():
    t = TRIGGERS.get("subinstruction")(SubinstructionConfig(cooldown=3))
    seq = [False, False, True, True, True, True, True]
    assert _run(t, seq) == [False, False, True, False, False, False, True]
    t.reset()
    assert _run(t, seq, unreliable_at={2}) == [False, False, True, True, False, False, False]  # unreliable lifts it
    t.reset()
    assert _run(t, seq, reliable=True) == [False] * 7  # already reliably localized: nothing to gain
    t.reset()
    t.decide(TriggerInput(0, ("sofa",), {"sofa": True}, {"sofa": False}))
    ok, why = t.decide(TriggerInput(1, ("bed",), {"bed": True}, {"bed": False}))
    assert ok, why  # a new query starts without the cooldown


def test_periodic_and_visibility():
    p = TRIGGERS.get("periodic")(TRIGGERS.get("periodic").Config(period=3))
    assert _run(p, [False] * 7) == [True, False, False, True, False, False, True]
    v = TRIGGERS.get("visibility")()
    assert _run(v, [False, True, True, False]) == [False, True, True, False]
    assert p.decide(TriggerInput(0, (), {}, {}))[0] is False  # nothing to ground


def test_trigger_configs_are_checked():
    with pytest.raises(ConfigError, match="period = 0"):
        TRIGGERS.get("periodic").Config(period=0)
    with pytest.raises(ConfigError, match="cooldown = -1"):
        SubinstructionConfig(cooldown=-1)
