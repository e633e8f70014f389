"""evaltool ablate: a row's look-ahead setting (instruction_manager_config.lookahead) refused before any run."""

from __future__ import annotations

import pytest

from tests.ablate.conftest import TABLE, write_table
from tests.adversarial.conftest import Unchanged, assert_error, run_cli


@pytest.mark.bad_input("inputs", "ablate")
@pytest.mark.parametrize("row, needle", [
    ("{name: x, set: {instruction_manager_config: {lookahead: 'no'}}}", "instruction_manager_config.lookahead = 'no': expected bool"),
    ("{name: x, set: {instruction_manager_config: {lookahead: 0}}}", "instruction_manager_config.lookahead = 0: expected bool"),
    ("{name: x, set: {instruction_manager_config: {lookahed: false}}}", "unknown key 'policy_config.instruction_manager_config.lookahed'"),
    ("{name: x, set: {instruction_manager_config: false}}", "policy_config.instruction_manager_config: expected a mapping, found bool"),
    ("{name: x, set: {instruction_manager: annotated, instruction_manager_config: {lookahead: false}}}",
     "instruction manager 'annotated' takes no settings"),
])
def test_a_bad_lookahead_row_names_the_file_and_the_key(capsys, tmp_path, two_bench, row, needle):
    mdir, root = two_bench
    table = write_table(tmp_path / "t.yaml", TABLE + f"  - {row}\n")
    before = Unchanged(tmp_path, root)
    code, _, err = run_cli(capsys, "ablate", str(table), "--out", str(tmp_path / "out"), "--manifest-dir", str(mdir),
                           "--datasets-root", str(root), "--quiet")
    assert_error(code, err, str(table), needle)
    before.check()
