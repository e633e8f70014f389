"""Motion and the goto driver test a forward step at the same points (a round-off regression)."""

from __future__ import annotations

import math

import numpy as np

from evaltool.geometry.grid import GridFrame
from evaltool.sim.motion import segment_samples, try_move
from evaltool.sim.navigable import NavigableMap


def test_round_off_in_a_step_length_adds_no_sample():
    step = 0.25
    longer = math.nextafter(step, 1.0)  # what |q - p| of a 0.25 m step along a heading can be
    assert segment_samples(longer, 0.05) == segment_samples(step, 0.05) == 20
    assert segment_samples(step + 0.0125, 0.05) == 21


def test_step_that_the_driver_checks_free_is_not_a_collision():
    # collisions are decided at the points segment_samples gives, the ones the driver checks
    frame = GridFrame(origin=(0.0, 0.0), resolution=0.05, shape=(20, 20))
    grid = np.ones(frame.shape, dtype=bool)
    p = np.array([0.30, 0.30])
    heading = math.radians(45.0)
    q = p + 0.25 * np.array([math.cos(heading), math.sin(heading)])
    n = segment_samples(float(np.linalg.norm(q - p)), frame.resolution)
    t = np.arange(1, n + 1) / n
    checked = frame.to_cell(p + t[:, None] * (q - p))
    navmap = NavigableMap(grid=grid, frame=frame, floor_height=0.0)
    end, collided = try_move(navmap, p, q, sliding=True)
    assert not collided and np.allclose(end, q)
    grid[checked[3, 0], checked[3, 1]] = False  # a cell the shared sampling does test
    _, collided = try_move(NavigableMap(grid=grid, frame=frame, floor_height=0.0), p, q, sliding=True)
    assert collided
