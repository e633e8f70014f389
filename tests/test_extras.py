"""Install extras: the one-line hint of a missing extra, from the command check and from a deep import."""

import pytest

from evaltool import extras
from evaltool.cli.main import main
from evaltool.errors import EvaltoolError, MissingExtraError


def _pretend_missing(monkeypatch, *modules):
    real = extras._installed
    monkeypatch.setattr(extras, "_installed", lambda m: m not in modules and real(m))


def test_require_names_the_extra_and_the_missing_modules(monkeypatch):
    extras.require("sim", "x")  # installed here (make setup installs [all,dev])
    _pretend_missing(monkeypatch, "open3d", "cv2")
    with pytest.raises(MissingExtraError) as err:
        extras.require("sim", "evaltool run")
    assert isinstance(err.value, EvaltoolError)
    assert str(err.value) == "evaltool run needs the [sim] extra (missing: open3d, cv2): pip install 'vln-evaltool[sim]'"
    with pytest.raises(KeyError):
        extras.require("nope", "x")


@pytest.mark.parametrize(
    "argv,extra",
    [
        (["run", "--limit", "1"], "sim"),
        (["datasets", "build"], "sim"),
        (["inspect", "x.mcap"], "logs"),
        (["import", "x.bag", "--profile", "realsense", "--instruction", "go", "-o", "o.mcap"], "logs"),
        (["score", "--episodes", "e.json", "--gt", "g.json", "--predictions", "p.json", "--distance", "geodesic:d"], "sim"),
        (["score", "some_run_dir"], "logs"),
    ],
)
def test_commands_print_one_install_line_and_exit_2(monkeypatch, capsys, argv, extra):
    _pretend_missing(monkeypatch, *extras.EXTRAS[extra])
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert err.startswith(f"evaltool {argv[0]}: error: ") and err.endswith(f"pip install 'vln-evaltool[{extra}]'")


def test_a_deep_missing_optional_import_becomes_the_same_line(monkeypatch, capsys):
    import evaltool.cli.report_cmd as report_cmd

    def boom(args):
        raise ModuleNotFoundError("No module named 'rosbags'", name="rosbags")

    monkeypatch.setattr(report_cmd, "run", boom)
    assert main(["report", "r"]) == 2
    assert capsys.readouterr().err.strip() == (
        "evaltool report: error: evaltool report needs the [logs] extra (missing: rosbags): pip install 'vln-evaltool[logs]'"
    )


def test_other_missing_modules_are_not_disguised(monkeypatch):
    import evaltool.cli.report_cmd as report_cmd

    def boom(args):
        raise ModuleNotFoundError("No module named 'evaltool.nothing'", name="evaltool.nothing")

    monkeypatch.setattr(report_cmd, "run", boom)
    with pytest.raises(ModuleNotFoundError):
        main(["report", "r"])
    assert extras.missing_extra(ModuleNotFoundError(name="google.protobuf"), "f").message.endswith("'vln-evaltool[logs]'")
