from dataclasses import dataclass

from evaltool.ablate.work import make_units


@dataclass(frozen=True)
class _Ep:
    episode_id: str
    scene_id: str


def _pending(sizes: dict[str, int], runs=("a", "b")) -> list:
    return [(run, _Ep(f"{scene}-{i}", scene)) for run in runs for scene, n in sizes.items() for i in range(n)]


def test_units_are_scene_groups_largest_first_and_the_last_groups_go_one_episode_at_a_time():
    pending = _pending({"s1": 12, "s2": 6, "s3": 3, "s4": 3})  # 24, 12, 6, 6 pairs
    units = make_units(pending, jobs=2)
    assert [u.index for u in units] == list(range(len(units)))
    assert sorted((k, e.episode_id) for u in units for k, e in u.items) == sorted((k, e.episode_id) for k, e in pending)
    assert all(len({e.scene_id for _, e in u.items}) == 1 and u.items[0][1].scene_id == u.scene_id for u in units)
    sizes = [len(u.items) for u in units]
    # 6 groups (24 -> 12 + 12, then one 12 -> 6 + 6: 12, 12, 6, 6, 6, 6), largest first, the last two one
    # episode a unit
    assert sizes == [12, 12, 6, 6] + [1] * 12
    assert sizes == sorted(sizes, reverse=True)


def test_one_job_or_few_groups_keep_whole_units():
    pending = _pending({"s1": 5, "s2": 2})
    assert [len(u.items) for u in make_units(pending, jobs=1)] == [5, 5, 4]  # halved to 3 units, kept whole
    assert [len(u.items) for u in make_units(_pending({"s1": 1}, runs=("a",)), jobs=2)] == [1]
    assert make_units([], jobs=2) == []
