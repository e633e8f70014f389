import pytest

from evaltool.errors import ConfigError
from evaltool.io.yamlfiles import load_yaml


def test_invalid_yaml_is_one_line_with_the_position(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("a: 1\nb: [1, 2\nc: 3\n")
    with pytest.raises(ConfigError) as info:
        load_yaml(p, "run config")
    msg = info.value.format()
    assert "bad.yaml: invalid YAML at line" in msg and "\n" not in msg


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="cannot read manifest"):
        load_yaml(tmp_path / "none.yaml", "manifest")


@pytest.mark.bad_input("inputs", "library")
def test_a_duplicate_in_a_flow_mapping_names_both_lines(tmp_path):
    p = tmp_path / "t.yaml"
    p.write_text("rows:\n  - {name: a,\n     name: b}\n")
    with pytest.raises(ConfigError, match=r"duplicate key 'name' at line 3 column 6 \(first at line 2\)"):
        load_yaml(p)


def test_a_merge_key_then_an_explicit_key_is_an_override(tmp_path):
    p = tmp_path / "t.yaml"
    p.write_text("base: &b {x: 1, y: 2}\nrow: {<<: *b, x: 3}\n")
    assert load_yaml(p)["row"] == {"x": 3, "y": 2}


@pytest.mark.bad_input("inputs", "library")
def test_text_that_is_not_utf8(tmp_path):
    p = tmp_path / "t.yaml"
    p.write_bytes(b"name: caf\xe9\n")
    with pytest.raises(ConfigError, match=r"the run config is not UTF-8 text \(byte 9\)"):
        load_yaml(p, "the run config")
