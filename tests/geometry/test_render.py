import cv2
import numpy as np
import pytest

from evaltool.errors import GeometryError
from evaltool.geometry.candidates import generate_candidates
from evaltool.geometry.obstacle_map import ObstacleMap
from evaltool.geometry.render import KIND_COLORS, PALETTE, MapLabel, RenderConfig, render_bev
from tests.geometry.synthetic import box_walls, look_around, scan


@pytest.fixture(scope="module")
def room():
    m = ObstacleMap()
    scan(m, box_walls(-3.0, -2.0, 3.0, 2.0), (0.0, 0.0), look_around())
    m.add_trajectory_point((1.0, 0.5))
    m.mark_visited((-1.5, 1.0))
    return m


def colour_at(img, uv):
    return tuple(int(v) for v in img[int(round(uv[1])), int(round(uv[0]))])


def test_heading_up_puts_the_wall_ahead_at_the_top(room):
    # facing +Y2 (heading pi/2): the wall at y = 2 is 2 m ahead -> 40 px above the centre
    r = render_bev(room, (0.0, 0.0), np.pi / 2, config=RenderConfig(size=(201, 201)))
    assert r.image.shape == (201, 201, 3) and r.image.dtype == np.uint8
    assert colour_at(r.image, (100, 100 - 41)) == tuple(PALETTE[3])  # obstacle (wall face + dilation)
    assert colour_at(r.image, (100, 100 - 20)) == tuple(PALETTE[1])  # free, 1 m ahead
    # the side wall at x = 3 is to the agent's right (facing +Y2, +X2 is right) -> image right
    assert colour_at(r.image, (100 + 61, 100)) == tuple(PALETTE[3])
    assert colour_at(r.image, (100 - 61, 100)) == tuple(PALETTE[3])  # x = -3 wall, image left
    assert colour_at(r.image, (100, 100 + 80)) == tuple(PALETTE[0])  # beyond the wall behind: unknown
    north = render_bev(room, (0.0, 0.0), np.pi / 2, config=RenderConfig(size=(201, 201), view="agent_north_up"))
    assert colour_at(north.image, (100, 100 - 61)) == tuple(PALETTE[3])  # x = 3 wall straight up
    assert colour_at(north.image, (100 - 41, 100)) == tuple(PALETTE[3])  # y = 2 wall to the left


def test_candidates_labels_and_png(room, tmp_path):
    cands = generate_candidates(room, (0.0, 0.0), 0.0)
    assert cands
    label = MapLabel("couch", np.array([-1.0, 0.5, -2.0]), (200, 30, 30))
    for view in ("agent_heading_up", "agent_north_up", "global_north_up"):
        r = render_bev(room, (0.0, 0.0), 0.0, cands, [label], RenderConfig(view=view))
        c = cands[0]
        uv = r.transform.plane_to_pixel(c.plane)
        ring = uv + np.array([6, 0])  # inside the marker, right of the id text
        assert colour_at(r.image, ring) == KIND_COLORS[c.kind]
        path = r.save_png(tmp_path / f"{view}.png")
        back = cv2.cvtColor(cv2.imread(str(path)), cv2.COLOR_BGR2RGB)
        assert np.array_equal(back, r.image)
    with pytest.raises(GeometryError, match="could not write"):
        r.save_png(tmp_path / "missing" / "x.png")


def _cands(points):
    from evaltool.geometry.candidates import Candidate, CandidateKind

    return [Candidate(i, CandidateKind.FRONTIER, (0, 0), np.asarray(p, float), np.array([-p[1], 0.0, -p[0]]))
            for i, p in enumerate(points)]


def test_close_candidates_get_separate_badges_and_off_crop_ones_sit_on_the_border(room):
    pts = [(1.0 + 0.05 * k, 0.5) for k in range(6)] + [(30.0, 0.0)]
    cfg = RenderConfig(size=(256, 256), radius=3.0, marker_radius=9)
    r = render_bev(room, (0.0, 0.0), 0.0, _cands(pts), config=cfg)
    assert sorted(r.badges) == list(range(7))
    xy = np.array([r.badges[i] for i in range(7)], dtype=float)
    d = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))
    assert d[~np.eye(7, dtype=bool)].min() >= 2 * 9  # no two badges overlap
    assert xy[6, 1] <= 9 + 3  # 30 m ahead, heading-up: on the top border


def test_radius_sets_the_scale_and_the_scale_bar_is_drawn(room):
    r = render_bev(room, (0.0, 0.0), 0.0, config=RenderConfig(size=(201, 201), radius=2.0))
    assert r.transform.meters_per_pixel == pytest.approx(0.02)
    # the 1 m bar (the nice length nearest 20 % of the width) runs 50 px from x = 8 at y = h - 12
    row = r.image[201 - 12]
    black = np.nonzero((row == 0).all(axis=1))[0]
    assert abs(black.min() - 8) <= 2 and abs(black.max() - (8 + 50)) <= 2  # line caps add a pixel or two
    fit = render_bev(room, (0.0, 0.0), 0.0, config=RenderConfig(size=(201, 201), fit_explored=True))
    assert 3.0 / 100 < fit.transform.meters_per_pixel < 4.5 / 100  # the room's far corner (3 m, 2 m) + walls
    assert render_bev(room, (0, 0), 0.0, config=RenderConfig(meters_per_pixel=0.1)).transform.meters_per_pixel == 0.1


@pytest.mark.parametrize("kw,msg", [({"size": (10, 10)}, "size"), ({"radius": 0}, "radius"),
                                    ({"meters_per_pixel": -1.0}, "meters_per_pixel"), ({"marker_radius": 1}, "marker_radius")])
def test_bad_render_config(kw, msg):
    with pytest.raises(GeometryError, match=msg):
        RenderConfig(**kw)
