"""Instructions from a followed route: events along the dense path (turns, room entries, via
landmarks, passing between two objects, the stop), each grounded on scene objects, worded from
templates.

A landmark is referable at a point when no other object of its category (``rxr`` style: of its
colour and category) lies within ``ambiguity_radius``; an event without a referable landmark is merged
into its neighbour; an episode whose goal cannot be referred to, or with fewer grounded steps than
the split needs, is rejected (:class:`~evaltool.datasets.routes.Rejection`).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from evaltool.data.episode import SubInstruction
from evaltool.data.pose import habitat_to_plane, wrap_angle
from evaltool.datasets.routes import Rejection, footprint_distance
from evaltool.scenes.generator.catalogue import color_name
from evaltool.scenes.scene import Scene

TEMPLATES: dict[str, tuple[str, ...]] = {
    "turn": ("turn {dir} at the {lm}", "at the {lm}, turn {dir}", "take a {dir} by the {lm}", "make a {dir} turn near the {lm}"),
    "enter": ("enter the {room} and head toward the {lm}", "go into the {room}, toward the {lm}",
              "walk into the {room} and look for the {lm}", "head into the {room} and approach the {lm}"),
    "enter_any": ("go through the door toward the {lm}", "walk through the doorway to the {lm}"),
    "via": ("walk to the {lm}", "head over to the {lm}", "go to the {lm}", "make your way to the {lm}"),
    "between": ("walk between the {a} and the {b}", "pass between the {a} and the {b}",
                "go through the gap between the {a} and the {b}"),
    "past": ("walk past the {lm}", "continue past the {lm}", "go by the {lm}", "keep going past the {lm}"),
    "stop": ("stop next to the {lm}", "wait by the {lm}", "stop when you reach the {lm}", "come to a stop beside the {lm}"),
}
RXR_PREFIX = ("", "then ", "after that, ", "now ")

#: the held-out bank: phrasings, motion verbs and relation words the ``dev`` bank never uses (the
#: directions left / right stay). ``test`` splits are worded from it, so a follower tuned to the
#: ``dev`` wording of ``val_unseen`` shows its over-fit as the gap between the two splits.
HELDOUT_TEMPLATES: dict[str, tuple[str, ...]] = {
    "turn": ("veer {dir} on arriving alongside the {lm}", "hang a {dir} just beyond the {lm}",
             "swing {dir} once level with the {lm}", "bear {dir} in the vicinity of the {lm}"),
    "enter": ("proceed inside the {room} in the direction of the {lm}", "move inside the {room} and advance on the {lm}",
              "step inside the {room}, seeking the {lm}", "cross inside the {room} and find the {lm}"),
    "enter_any": ("cross the threshold in the direction of the {lm}", "step out of this space, seeking the {lm}"),
    "via": ("proceed as far as the {lm}", "travel up alongside the {lm}", "move in front of the {lm}",
            "advance until the {lm}"),
    "between": ("slip in the middle of the {a} and the {b}", "squeeze amid the {a} and the {b}",
                "move with the {a} on one side and the {b} on the other"),
    "past": ("proceed beyond the {lm}", "move alongside the {lm} and carry on", "travel on beyond the {lm}",
             "advance along the {lm} and onward"),
    "stop": ("halt in the vicinity of the {lm}", "pause in front of the {lm}", "stand still facing the {lm}",
             "finish up alongside the {lm}"),
}
HELDOUT_RXR_PREFIX = ("", "subsequently, ", "afterwards, ", "from there, ")

#: template banks by name (a split's ``wording``): ``dev`` for development splits, ``heldout`` for ``test``
TEMPLATE_BANKS: dict[str, tuple[dict[str, tuple[str, ...]], tuple[str, ...]]] = {
    "dev": (TEMPLATES, RXR_PREFIX),
    "heldout": (HELDOUT_TEMPLATES, HELDOUT_RXR_PREFIX),
}
#: version of the template banks; part of every split's build cache key (a changed wording rebuilds)
WORDING_VERSION = 1


@dataclass(frozen=True)
class InstructionConfig:
    """Instruction writing.

    Attributes:
        turn_deg: least heading change (deg) over ``turn_window`` m each side that counts as a turn.
        turn_window: path length (m) before and after a point that defines its turn.
        landmark_radius: farthest plane distance (m) from an event point to a landmark's footprint.
        ambiguity_radius: another same-category object within this distance (m) makes a reference ambiguous.
        between_radius: both objects of a "between" must lie within this distance (m) of the path.
        min_event_gap: events closer than this along the path (m) are merged.
    """

    turn_deg: float = 50.0
    turn_window: float = 1.0
    landmark_radius: float = 1.5
    ambiguity_radius: float = 3.0
    between_radius: float = 0.9
    min_event_gap: float = 1.0


@dataclass
class _Event:
    index: int
    kind: str
    ids: list[int]
    text: str


def room_type(name: str) -> str:
    """``bedroom 2`` -> ``bedroom``."""
    return re.sub(r"\s+\d+$", "", name)


class RouteDescriber:
    """Writes the sub-instructions of one followed route (``style`` ``r2r`` or ``rxr``) from the
    template bank ``wording`` (``dev`` or ``heldout``)."""

    def __init__(self, scene: Scene, style: str, rng: np.random.Generator, cfg: InstructionConfig, wording: str = "dev"):
        self.scene, self.style, self.rng, self.cfg = scene, style, rng, cfg
        self.templates, self.prefixes = TEMPLATE_BANKS[wording]
        self.ids = sorted(scene.objects)
        self.centres = habitat_to_plane(np.stack([scene.objects[i].center for i in self.ids])) if self.ids else np.zeros((0, 2))
        self.used: set[int] = set()

    # --- wording ----------------------------------------------------------------------------
    def _pick(self, kind: str) -> str:
        options = self.templates[kind]
        return options[int(self.rng.integers(len(options)))]

    def _side(self, oid: int, point: np.ndarray, heading: float) -> str:
        c = self.centres[self.ids.index(oid)]
        a = float(wrap_angle(math.atan2(c[1] - point[1], c[0] - point[0]) - heading))
        if abs(a) < math.radians(30):
            return "ahead of you"
        if abs(a) > math.radians(150):
            return "behind you"
        return "on your left" if a > 0 else "on your right"

    def name(self, oid: int, point: np.ndarray, heading: float, *, side: bool = True) -> str:
        obj = self.scene.objects[oid]
        if self.style == "r2r":
            return obj.category
        text = f"{color_name(obj.color)} {obj.category}"
        return f"{text} {self._side(oid, point, heading)}" if side else text

    # --- grounding --------------------------------------------------------------------------
    def _referable(self, oid: int, point: np.ndarray) -> bool:
        obj = self.scene.objects[oid]
        near = np.linalg.norm(self.centres - point[None], axis=1) <= self.cfg.ambiguity_radius
        for j, other in zip(self.ids, near, strict=True):
            if not other or j == oid:
                continue
            o = self.scene.objects[j]
            if o.category == obj.category and (self.style == "r2r" or color_name(o.color) == color_name(obj.color)):
                return False
        return True

    def landmark_near(self, point: np.ndarray, *, exclude=(), room: str | None = None) -> int | None:
        """The nearest referable, unused object within ``landmark_radius`` of ``point``."""
        best, best_d = None, self.cfg.landmark_radius
        for oid in self.ids:
            if oid in self.used or oid in exclude:
                continue
            obj = self.scene.objects[oid]
            if room is not None and obj.room != room:
                continue
            d = float(footprint_distance(obj, point[None])[0])
            if d <= best_d and self._referable(oid, point):
                best, best_d = oid, d
        return best

    def _room_at(self, point: np.ndarray) -> str | None:
        for name, box in self.scene.rooms.items():
            if box[0, 0] <= point[0] <= box[1, 0] and box[0, 1] <= point[1] <= box[1, 1]:
                return name
        return None

    # --- events -----------------------------------------------------------------------------
    def _turns(self, pts: np.ndarray) -> list[tuple[int, float]]:
        step = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        if len(step) == 0:
            return []
        spacing = max(float(np.median(step)), 1e-3)
        k = max(1, int(round(self.cfg.turn_window / spacing)))
        out = []
        delta = np.zeros(len(pts))
        for i in range(k, len(pts) - k):
            a, b = pts[i] - pts[i - k], pts[i + k] - pts[i]
            delta[i] = wrap_angle(math.atan2(b[1], b[0]) - math.atan2(a[1], a[0]))
        big = np.abs(delta) >= math.radians(self.cfg.turn_deg)
        i = 0
        while i < len(pts):
            if big[i]:
                j = i
                while j < len(pts) and big[j]:
                    j += 1
                m = i + int(np.argmax(np.abs(delta[i:j])))
                out.append((m, float(delta[m])))
                i = j
            else:
                i += 1
        return out

    def _between(self, pts: np.ndarray, headings: np.ndarray, lo: int, hi: int):
        for i in range(lo, hi):
            p, h = pts[i], headings[i]
            close = []
            for oid in self.ids:
                if oid in self.used or self.scene.objects[oid].category == "rug":  # walked over, not between
                    continue
                if float(footprint_distance(self.scene.objects[oid], p[None])[0]) <= self.cfg.between_radius:
                    close.append(oid)
            left = [o for o in close if self._side(o, p, h) == "on your left" and self._referable(o, p)]
            right = [o for o in close if self._side(o, p, h) == "on your right" and self._referable(o, p)]
            if left and right:
                return i, left[0], right[0]
        return None

    def describe(
        self, locations: np.ndarray, headings: np.ndarray, goal_object: int, via: tuple[int, ...], n_range: tuple[int, int]
    ) -> list[SubInstruction] | Rejection:
        pts = habitat_to_plane(locations)
        travel = np.zeros(len(pts))
        d = np.diff(pts, axis=0)
        if len(d):
            travel[:-1] = np.arctan2(d[:, 1], d[:, 0])
            travel[-1] = travel[-2] if len(travel) > 1 else headings[-1]
        end = len(pts) - 1
        if not self._referable(goal_object, pts[end]):
            return Rejection("goal object is ambiguous")
        self.used = {goal_object, *via}
        events: list[_Event] = []
        for oid in via:
            i = int(np.argmin(footprint_distance(self.scene.objects[oid], pts)))
            events.append(_Event(i, "via", [oid], self._pick("via").format(lm=self.name(oid, pts[i], travel[i], side=False))))
        rooms = [self._room_at(p) for p in pts]
        for i in range(1, len(pts)):
            if rooms[i] is not None and rooms[i - 1] is not None and rooms[i] != rooms[i - 1]:
                j = min(i + 4, end)
                oid = self.landmark_near(pts[j], room=rooms[i]) or self._room_landmark(rooms[i], pts[j])
                if oid is None:
                    continue
                self.used.add(oid)
                room = room_type(rooms[i])
                unique = sum(room_type(r) == room for r in self.scene.rooms) == 1
                lm = self.name(oid, pts[j], travel[j])
                text = self._pick("enter").format(room=room, lm=lm) if unique else self._pick("enter_any").format(lm=lm)
                events.append(_Event(i, "enter", [oid], text))
        for i, delta in self._turns(pts):
            oid = self.landmark_near(pts[i])
            if oid is None:
                continue
            self.used.add(oid)
            text = self._pick("turn").format(dir="left" if delta > 0 else "right", lm=self.name(oid, pts[i], travel[max(i - 1, 0)]))
            events.append(_Event(i, "turn", [oid], text))
        events.sort(key=lambda e: e.index)
        events = [e for e in events if e.index < end - 2]
        merged: list[_Event] = []
        gap = self.cfg.min_event_gap / 0.25
        for e in events:
            if merged and e.index - merged[-1].index < gap:
                merged[-1] = _Event(merged[-1].index, merged[-1].kind, merged[-1].ids + e.ids, f"{merged[-1].text} and {e.text}")
            else:
                merged.append(e)
        between = self._between(pts, travel, 1, merged[0].index if merged else end)
        if between is not None:
            i, a, b = between
            self.used.update((a, b))
            text = self._pick("between").format(a=self.name(a, pts[i], travel[i], side=False), b=self.name(b, pts[i], travel[i], side=False))
            merged.insert(0, _Event(i, "between", [a, b], text))
        stop = _Event(end, "stop", [goal_object], self._pick("stop").format(lm=self.name(goal_object, pts[end], travel[end], side=False)))
        steps = [*merged, stop]
        while len(steps) < n_range[0]:
            if not self._split_longest(steps, pts, travel):
                return Rejection("too few landmarks along the route")
        while len(steps) > n_range[1]:
            k = int(np.argmin([steps[i + 1].index - steps[i].index for i in range(len(steps) - 1)]))
            a, b = steps[k], steps[k + 1]
            steps[k : k + 2] = [_Event(b.index, b.kind, a.ids + b.ids, f"{a.text}, then {b.text}")]
        return [self._finish(e, i) for i, e in enumerate(steps)]

    def _room_landmark(self, room: str, point: np.ndarray) -> int | None:
        inside = [o for o in self.ids if self.scene.objects[o].room == room and o not in self.used and self._referable(o, point)]
        if not inside:
            return None
        d = [float(np.linalg.norm(self.centres[self.ids.index(o)] - point)) for o in inside]
        return inside[int(np.argmin(d))]

    def _split_longest(self, steps: list[_Event], pts: np.ndarray, travel: np.ndarray) -> bool:
        bounds = [0] + [e.index for e in steps]
        order = np.argsort([bounds[i] - bounds[i + 1] for i in range(len(steps))])  # longest first
        for k in order:
            lo, hi = bounds[k], bounds[k + 1]
            if hi - lo < 8:
                continue
            for i in range((lo + hi) // 2, hi - 2):
                oid = self.landmark_near(pts[i])
                if oid is not None:
                    self.used.add(oid)
                    text = self._pick("past").format(lm=self.name(oid, pts[i], travel[i]))
                    steps.insert(int(k), _Event(i, "past", [oid], text))
                    return True
        return False

    def _finish(self, e: _Event, position: int) -> SubInstruction:
        text = e.text
        if self.style == "rxr" and position > 0:
            text = self.prefixes[int(self.rng.integers(len(self.prefixes)))] + text
        text = text[0].upper() + text[1:] + "."
        cats = tuple(self.scene.objects[o].category for o in e.ids)
        return SubInstruction(text=text, landmarks=cats, landmark_ids=tuple(str(o) for o in e.ids))


def join_instruction(subs: list[SubInstruction]) -> str:
    """The full instruction text: the sub-instructions in order."""
    return " ".join(s.text for s in subs)
