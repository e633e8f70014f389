"""``TaskView``: the goal-free view of an episode that every non-privileged component gets.

It holds the instruction as text and what the instruction manager derived from it (sub-goals with
landmark query labels, motion verb and spatial relation); never the goals, the ground-truth path,
the reference path or the benchmark's landmark ids and centres. Built with :meth:`TaskView.of`,
which copies only those fields out of an :class:`~evaltool.data.episode.Episode`.
"""

from __future__ import annotations

from dataclasses import dataclass

from evaltool.perception.progress import SubGoal

__all__ = ["SubGoal", "TaskView"]


@dataclass(frozen=True)
class TaskView:
    """What a non-privileged component knows about the task.

    Attributes:
        episode_id: the episode id (for caches, logs and replays).
        scene_id: the scene's id (which building; no positions).
        instruction: the full instruction text.
        language: the instruction's language where known (RxR), else ``None``.
        sub_goals: the instruction manager's decomposition (one item holding the whole text in
            ``full`` instruction mode).
        mode: ``subinstructions`` or ``full``.
    """

    episode_id: str
    scene_id: str
    instruction: str
    language: str | None = None
    sub_goals: tuple[SubGoal, ...] = ()
    mode: str = "subinstructions"

    @classmethod
    def of(cls, episode, sub_goals: tuple[SubGoal, ...] = (), mode: str = "subinstructions") -> TaskView:
        """The goal-free view of ``episode``: id, scene id, instruction text and language only."""
        ins = episode.instruction
        return cls(str(episode.episode_id), str(episode.scene_id), str(ins.text),
                   getattr(ins, "language", None), tuple(sub_goals), mode)
