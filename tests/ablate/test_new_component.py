"""A component registered anywhere is an ablation axis at once: this file registers a trigger (nothing
else is edited) and ``ablate``'s validation resolves it through the registry, with its settings checked
against its ``Config``; a name no registry holds is one clear line naming the file, the row and the
registered names."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from evaltool.ablate.suite import RunSpec, load_table, resolve_table
from evaltool.errors import ConfigError, RegistryError
from evaltool.perception.triggers import TRIGGERS, Trigger, TriggerInput
from evaltool.registry import Registry
from tests.adversarial.conftest import Unchanged, assert_error, run_cli

TABLE = """\
table: axis
base: {{policy: sparsenav, policy_config: {{decision_maker: oracle}}}}
splits: [{{benchmark: test-two, split: val_unseen, metrics: [sr, trigger_precision]}}]
default: default
rows:
  - {{name: default}}
  - {{name: every other, set: {set}}}
"""


@dataclass(frozen=True)
class EveryOtherConfig:
    phase: int = 0

    def __post_init__(self):
        if self.phase not in (0, 1):
            raise ConfigError(f"phase = {self.phase!r}: expected 0 or 1")


class EveryOther(Trigger):
    """Fires at every other decision."""

    name = "every-other"
    Config = EveryOtherConfig

    def decide(self, s: TriggerInput) -> tuple[bool, str]:
        fire = s.index % 2 == self.config.phase
        return fire, "every other decision" if fire else ""


@pytest.fixture()
def every_other(monkeypatch):
    monkeypatch.setitem(TRIGGERS._items, "every-other", EveryOther)  # as @TRIGGERS.register would, undone after


def _table(tmp_path, set_):
    path = tmp_path / "axis.yaml"
    path.write_text(TABLE.format(set=set_))
    return path


def test_a_newly_registered_trigger_is_an_ablation_row(every_other, tmp_path):
    table = load_table(_table(tmp_path, "{schedule: on-demand, trigger: every-other, trigger_config: {phase: 1}}"))
    cells = resolve_table(table).cells
    assert [type(c) for c in cells] == [RunSpec, RunSpec]
    row = cells[1].config.policy_config
    assert row["trigger"] == "every-other" and row["trigger_config"] == {"phase": 1}
    from evaltool.agent.policy import make_policy

    trigger = make_policy(cells[1].config.policy, cells[1].config.policy_mapping()).make_trigger()
    assert isinstance(trigger, EveryOther) and trigger.config == EveryOtherConfig(phase=1)
    fired = [trigger.decide(TriggerInput(i, ("sofa",), {}, {}))[0] for i in range(4)]
    assert fired == [False, True, False, True]


@pytest.mark.bad_input("inputs", "ablate")
def test_the_new_triggers_settings_are_checked_against_its_config(every_other, tmp_path):
    table = load_table(_table(tmp_path, "{trigger: every-other, trigger_config: {phase: 2}}"))
    with pytest.raises(ConfigError) as exc:
        resolve_table(table)
    assert str(table.path) in str(exc.value) and "every other" in str(exc.value) and "phase = 2" in str(exc.value)


@pytest.mark.bad_input("names", "ablate")
def test_a_typo_of_the_new_trigger_names_the_file_the_row_and_the_registered_names(every_other, tmp_path, capsys):
    path = _table(tmp_path, "{trigger: every-othr}")
    out = tmp_path / "out"
    unchanged = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, "ablate", path, "--out", out, "--quiet")
    assert_error(code, err, str(path), "record every other",
                 "policy_config.trigger: unknown trigger 'every-othr'; valid names: every-other, periodic, "
                 "subinstruction, visibility; did you mean 'every-other'?")
    unchanged.check()


@pytest.mark.bad_input("names", "library")
def test_a_registry_refuses_a_component_of_the_wrong_type_at_registration():
    with pytest.raises(RegistryError, match="cannot register 'not-a-trigger' as a trigger: .* is not a Trigger subclass"):
        TRIGGERS.register("not-a-trigger")(EveryOtherConfig)
    assert "not-a-trigger" not in TRIGGERS
    shapes: Registry[float] = Registry("number", base=float)
    with pytest.raises(RegistryError, match="cannot register 'two' as a number: '2' is not a float"):
        shapes.add("two", "2")
    shapes.add("half", 0.5)
    assert shapes.get("half") == 0.5


@pytest.mark.bad_input("inputs", "library")
def test_a_component_without_settings_refuses_some():
    from evaltool.perception.instructions import INSTRUCTION_MANAGERS

    assert INSTRUCTION_MANAGERS.spec("annotated", None, where="policy_config.instruction_manager_config").config is None
    with pytest.raises(ConfigError, match=r"instruction manager 'annotated' takes no settings \(policy_config"):
        INSTRUCTION_MANAGERS.spec("annotated", {"lookahead": True}, where="policy_config.instruction_manager_config")
