"""What stands behind a score's distances, said in every output of ``evaltool score``: where SPL's d0
came from, and that Euclidean distances to the goal are lower bounds of the geodesic ones."""

from __future__ import annotations

from evaltool.metrics.context import D0_FROM_EPISODE, MetricContext, mixed_label
from evaltool.metrics.distance import EuclideanDistance

#: the metrics whose values depend on the distance to the goal
DISTANCE_METRICS = ("ne", "oracle_ne", "sr", "osr", "spl", "sdtw")

EUCLIDEAN_NOTE = (
    "Euclidean distance to the goal is a lower bound of the geodesic one (VLN-CE's), so NE and oracle NE can "
    "read low and SR, OSR, SPL and SDTW high (success through walls); --distance graph:DIR (MP3D navigation "
    "graphs) or geodesic:SCENES_DIR (your scans) gives geodesic ones"
)


def euclidean_episodes(ctx: MetricContext) -> list[bool]:
    """Per episode, whether its distances to the goal are Euclidean (not logged by a simulator)."""
    euclidean = isinstance(ctx.distance, EuclideanDistance)
    return [euclidean and src != "logged" for src in ctx.distance_sources]


def euclidean_note(ctx: MetricContext) -> str | None:
    """The lower-bound note where any episode's distances to the goal are Euclidean, else ``None``."""
    n = sum(euclidean_episodes(ctx))
    if not n:
        return None
    return EUCLIDEAN_NOTE if n == len(ctx) else f"{n} of {len(ctx)} episodes (those without logged distances): {EUCLIDEAN_NOTE}"


def d0_note(ctx: MetricContext) -> str | None:
    """The fallback note where an episode has no ``info.geodesic_distance``, else ``None``."""
    missing = [i for i, src in enumerate(ctx.d0_sources) if src != D0_FROM_EPISODE]
    if not missing:
        return None
    label = mixed_label([ctx.d0_sources[i] for i in missing], ctx.distance.spec)
    if len(missing) == len(ctx):
        return (f"SPL d0: no episode has {D0_FROM_EPISODE}; d0 is the {label} start-to-goal distance "
                "(VLN-CE takes the geodesic one from the episode file)")
    ids = [ctx.episodes[i].episode_id for i in missing]
    shown = ", ".join(ids[:5]) + (", ..." if len(ids) > 5 else "")
    has, their = ("has", "its") if len(missing) == 1 else ("have", "their")
    return (f"SPL d0: {len(missing)} of {len(ctx)} episodes {has} no {D0_FROM_EPISODE} ({shown}); {their} d0 is the "
            f"{label} start-to-goal distance (d0_source in the per-episode rows)")
