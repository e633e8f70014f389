"""The agent state M_t: progress q_t, the frame ring buffer E_t, the read-only view."""

from __future__ import annotations

import numpy as np
import pytest

from evaltool.agent.state import AgentState, FrameBuffer, Progress
from evaltool.data.observation import CameraIntrinsics, Observation, TruthFrame
from evaltool.errors import ConfigError


def _obs(k):
    intr = CameraIntrinsics.from_hfov(90, 4, 4)
    return TruthFrame(np.full((4, 4), 1.0, np.float32), intr, np.eye(4), timestamp_ns=k,
                      instance_ids=np.zeros((4, 4), np.int32))


def test_progress_advances_to_done_and_flags_completed():
    p = Progress(3)
    assert (p.active, p.done, p.completed_flags()) == (0, False, [False, False, False])
    p = p.advance().advance()
    assert (p.active, p.completed_flags()) == (2, [True, True, False])
    p = p.advance()
    assert p.done and p.advance() is p and p.completed == frozenset({0, 1, 2})
    with pytest.raises(ConfigError, match="active index 4 outside 0..3"):
        Progress(3, active=4)


def test_frame_buffer_keeps_the_last_k_without_instance_images():
    buf = FrameBuffer(2)
    for k in range(5):
        buf.push(_obs(k))
    assert [f.timestamp_ns for f in buf.frames()] == [3, 4]
    assert all(type(f) is Observation and not hasattr(f, "instance_ids") for f in buf.frames())
    none = FrameBuffer(0)
    none.push(_obs(0))
    assert none.frames() == () and len(none) == 0
    with pytest.raises(ConfigError, match="frame_memory = -1"):
        FrameBuffer(-1)


def test_state_view_is_a_snapshot():
    class _Map:
        def __init__(self):
            self.updates = 0

        def update(self, obs):
            self.updates += 1

    state = AgentState(_Map(), None, FrameBuffer(1), Progress(2))
    state.observe(_obs(0))
    state.query = ("couch",)
    view = state.view()
    state.progress = state.progress.advance()
    state.query = ("bed",)
    assert view.progress.active == 0 and view.query == ("couch",) and state.omap.updates == 1
    assert view.landmarks == () and len(view.frames) == 1
