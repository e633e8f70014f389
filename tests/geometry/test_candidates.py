import numpy as np
import pytest

from evaltool.errors import GeometryError, RegistryError
from evaltool.geometry.astar import astar
from evaltool.geometry.candidates import (
    CANDIDATE_SETS,
    CandidateIds,
    CandidateKind,
    generate_candidates,
    navigation_context,
)
from evaltool.geometry.config import CandidateConfig
from evaltool.geometry.obstacle_map import ObstacleMap
from tests.geometry.synthetic import corridor, look_around, scan, t_junction

K = CandidateKind


@pytest.fixture(scope="module")
def corridor_map():
    m = ObstacleMap()
    scan(m, corridor(), (0.0, 0.0), look_around())
    return m


@pytest.fixture(scope="module")
def junction_map():
    m = ObstacleMap()
    scan(m, t_junction(), (1.2, 0.0), look_around())
    return m


def test_straight_corridor_has_one_frontier_at_its_open_end(corridor_map):
    cands = generate_candidates(corridor_map, (0.0, 0.0), 0.0, candidate_set="frontier")
    assert len(cands) == 1
    (f,) = cands
    # the corridor is closed 30 m away; the sensor sees 10 m, so the open end is the range limit
    assert f.kind is K.FRONTIER and 8.5 < f.plane[0] < 10.0 and abs(f.plane[1]) < 0.5
    assert f.size >= 20  # spans the corridor width less the inflation
    assert np.allclose(f.position, [-f.plane[1], 0.0, -f.plane[0]])
    ctx = navigation_context(corridor_map, (0.0, 0.0), 0.0, 0.5)
    assert ctx.reachable[f.cell] and astar(corridor_map.navigable, ctx.agent_cell, f.cell) is not None


def test_t_junction_left_right_reachable_front_projected_off_the_wall(junction_map):
    cfg = CandidateConfig()
    cands = {c.kind: c for c in generate_candidates(junction_map, (1.2, 0.0), 0.0, cfg, candidate_set="local")}
    assert set(cands) == {K.LOCAL_FRONT, K.LOCAL_LEFT, K.LOCAL_RIGHT}
    ctx = navigation_context(junction_map, (1.2, 0.0), 0.0, 0.5)
    phi = np.deg2rad(cfg.local_angle_deg)
    for kind, sign in ((K.LOCAL_LEFT, 1), (K.LOCAL_RIGHT, -1)):
        c = cands[kind]
        ideal = np.array([1.2, 0.0]) + 1.5 * np.array([np.cos(sign * phi), sign * np.sin(phi)])
        assert not c.projected and np.allclose(c.plane, ideal)
        assert ctx.reachable[c.cell] and astar(junction_map.navigable, ctx.agent_cell, c.cell) is not None
    front = cands[K.LOCAL_FRONT]
    # the ideal point (2.7, 0) lies in the far wall (x 2.5..2.7): moved back to free, connected space
    assert front.projected and 2.0 < front.plane[0] < 2.5 - 0.1 and abs(front.plane[1]) < 0.1
    assert ctx.reachable[front.cell] and not junction_map.inflated[front.cell]


def test_candidate_set_axis():
    assert CANDIDATE_SETS.names() == ["frontier", "frontier+front", "frontier+front+sides", "local"]
    m = ObstacleMap()
    scan(m, corridor(), (0.0, 0.0), look_around())
    kinds = {name: {c.kind for c in generate_candidates(m, (0.0, 0.0), 0.0, candidate_set=name)}
             for name in CANDIDATE_SETS}
    assert kinds["frontier"] == {K.FRONTIER}
    assert kinds["local"] <= {K.LOCAL_FRONT, K.LOCAL_LEFT, K.LOCAL_RIGHT} and K.LOCAL_FRONT in kinds["local"]
    assert kinds["frontier+front"] == {K.FRONTIER, K.LOCAL_FRONT}
    assert kinds["frontier+front+sides"] == kinds["frontier"] | kinds["local"]
    with pytest.raises(RegistryError, match="valid names"):
        generate_candidates(m, (0.0, 0.0), 0.0, candidate_set="frontiers+local")


def test_ids_are_stable_across_decisions_and_small(corridor_map):
    ids = CandidateIds(match_radius=0.5)
    first = generate_candidates(corridor_map, (0.0, 0.0), 0.0, ids=ids)
    assert sorted(c.id for c in first) == list(range(len(first)))
    second = generate_candidates(corridor_map, (0.1, 0.0), 0.0, ids=ids)  # moved 10 cm
    assert {c.kind: c.id for c in first} == {c.kind: c.id for c in second}
    # a candidate set without the old ones hands out the lowest free ids again
    third = generate_candidates(corridor_map, (0.1, 0.0), 0.0, candidate_set="frontier", ids=ids)
    front_id = next(c.id for c in second if c.kind is K.FRONTIER)
    assert [c.id for c in third] == [front_id]


def test_visited_flag_and_agent_outside_navigable_space(corridor_map):
    m = ObstacleMap()
    scan(m, corridor(), (0.0, 0.0), look_around())
    (f,) = generate_candidates(m, (0.0, 0.0), 0.0, candidate_set="frontier")
    m.mark_visited(f.plane + [0.0, 0.3])
    (g,) = generate_candidates(m, (0.0, 0.0), 0.0, candidate_set="frontier")
    assert g.visited and not f.visited
    with pytest.raises(GeometryError, match="no navigable cell"):
        generate_candidates(m, (0.0, 5.0), 0.0)
