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
