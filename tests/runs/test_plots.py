"""`evaltool plot RUN_DIR`: one readable top-down PNG per episode, drawn in the right place."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from evaltool.cli.main import main
from evaltool.reports.trajectory_plot import TopDownMap, is_episode_picture
from tests.adversarial.conftest import Unchanged, assert_error, run_cli


@pytest.fixture(scope="module")
def run_dir(tiny_bench, tmp_path_factory):
    mdir, root, _ = tiny_bench
    out = tmp_path_factory.mktemp("plot-run") / "run"
    assert main(["run", "--benchmark", "test-tiny", "--policy", "sparsenav-oracle", "--limit", "2", "--manifests", str(mdir),
                 "--datasets-root", str(root), "--out", str(out), "--quiet"]) == 0
    return out


def test_the_grid_lands_where_its_cells_are():
    # a 2 x 3 grid at plane origin (10, 20), 1 m cells; only cell (row 0, col 2) navigable
    grid = np.zeros((2, 3), dtype=bool)
    grid[0, 2] = True
    image, (left, right, bottom, top) = TopDownMap(grid, (10.0, 20.0), 1.0).image_and_extent()
    assert image.shape == (3, 2) and (left, right, bottom, top) == (-22.0, -20.0, 10.0, 13.0)
    # cell (0, 2): plane centre (12.5, 20.5) = Habitat x -20.5, z -12.5, drawn at (x, -z) = (-20.5, 12.5)
    (vi, hi), = np.argwhere(image)  # origin "lower": vertical index from the bottom, horizontal from the left
    assert (left + hi + 0.5, bottom + vi + 0.5) == (-20.5, 12.5)


def test_a_picture_per_episode_with_map_and_paths(run_dir, capsys):
    code, out, err = run_cli(capsys, "plot", str(run_dir))
    assert code == 0, err
    written = out.split()
    assert [p.rsplit("/", 1)[-1] for p in written] == ["1.png", "2.png"]
    for path in written:
        assert is_episode_picture(path)
        rgb = np.asarray(Image.open(path).convert("RGB")).astype(int)
        assert rgb.shape[0] > 600 and rgb.shape[1] > 600
        navigable = np.all(np.abs(rgb - 219) <= 2, axis=-1).mean()  # the map's grey
        blue = ((np.abs(rgb[..., 0] - 31) < 20) & (np.abs(rgb[..., 1] - 119) < 20) & (np.abs(rgb[..., 2] - 180) < 20)).sum()
        green = ((np.abs(rgb[..., 0] - 44) < 20) & (np.abs(rgb[..., 1] - 160) < 20) & (np.abs(rgb[..., 2] - 44) < 20)).sum()
        assert navigable > 0.05 and blue > 200 and green > 200  # map, predicted path, reference path
    # again: its own pictures are replaced
    code, out2, _ = run_cli(capsys, "plot", str(run_dir), "--episodes", "2", "--out", str(run_dir / "plots"))
    assert code == 0 and out2.split() == written[1:]


@pytest.mark.bad_input("outputs", "plot")
def test_a_png_it_did_not_write_is_kept(run_dir, tmp_path, capsys):
    out = tmp_path / "pictures"
    out.mkdir()
    (out / "1.png").write_bytes(b"\x89PNG\r\n\x1a\nmine")
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, "plot", str(run_dir), "--out", str(out))
    assert_error(code, err, "1.png is there already and evaltool plot did not write it")
    guard.check()


@pytest.mark.bad_input("inputs", "plot")
@pytest.mark.parametrize("extra, says", [
    (["--episodes", "77"], "the run has no trajectory of episode '77'"),
    (["--limit", "0"], "expected a count >= 1"),
])
def test_bad_options(run_dir, tmp_path, capsys, extra, says):
    guard = Unchanged(tmp_path)
    try:
        code, _, err = run_cli(capsys, "plot", str(run_dir), "--out", str(tmp_path / "p"), *extra)
    except SystemExit as exc:  # argparse's own refusal
        code, err = exc.code, capsys.readouterr().err.strip().splitlines()[-1]
    assert code == 2 and says in err
    guard.check()


@pytest.mark.bad_input("outputs", "plot")
def test_out_that_is_a_file_or_an_input(run_dir, tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    guard = Unchanged(tmp_path, run_dir)
    code, _, err = run_cli(capsys, "plot", str(run_dir), "--out", str(f))
    assert_error(code, err, "file")
    code, _, err = run_cli(capsys, "plot", str(run_dir), "--out", str(run_dir / "trajectories.jsonl"))
    assert_error(code, err)
    guard.check()


@pytest.mark.bad_input("inputs", "plot")
def test_a_folder_that_is_not_a_run(tmp_path, capsys):
    code, _, err = run_cli(capsys, "plot", str(tmp_path))
    assert_error(code, err, "not a run folder")
    assert not any(tmp_path.iterdir())
