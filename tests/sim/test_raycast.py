"""evaltool.sim.raycast: open3d imported without its plotly viewer until that is used."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import pytest

pytest.importorskip("open3d", reason="the ray caster is open3d's")

# in a fresh interpreter: a test process may have imported open3d (and dash) already
SCRIPT = textwrap.dedent("""
    import json, sys
    import numpy as np
    from evaltool.scenes.generator import generate_scene
    from evaltool.sim.raycast import RayCaster
    caster = RayCaster(generate_scene(0))
    d = caster.hit_distance(np.array([[0.0, 1.0, 0.0]]), np.array([0.0, -1.0, 0.0]))
    before = {m: m in sys.modules for m in ("open3d", "dash", "plotly", "flask")}
    import open3d as o3d
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.random.default_rng(0).random((20, 3))))
    fig = o3d.visualization.get_plotly_fig([pc])  # the stand-in imports the real viewer
    from open3d.visualization import draw_plotly as viewer
    print(json.dumps({"before": before, "hit": float(d[0]), "figure": type(fig).__name__,
                      "dash_after": "dash" in sys.modules, "module_name": getattr(viewer, "get_point_object").__name__}))
""")


def test_ray_casting_imports_no_plotly_viewer_and_the_viewer_still_works_when_used():
    out = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, check=True).stdout
    res = json.loads(out.strip().splitlines()[-1])
    assert res["before"] == {"open3d": True, "dash": False, "plotly": False, "flask": False}
    assert 0.0 < res["hit"] < 10.0  # the caster works: the ray from 1 m up hits the floor below
    assert res["figure"] == "Figure" and res["dash_after"]
    assert res["module_name"] == "get_point_object"  # other names of the module reach the real one


def test_an_open3d_imported_before_is_returned_as_it_is():
    script = ("import sys, open3d; from evaltool.sim.raycast import PLOTLY_VIEWER, import_open3d; "
              "m = sys.modules[PLOTLY_VIEWER]; print(import_open3d() is open3d, type(m).__name__, 'dash' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["True", "module", "True"]
