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
    # s1's 10 pairs halved between two episodes (4 + 6: no boundary at 5), s2 kept whole
    assert [len(u.items) for u in make_units(pending, jobs=1)] == [6, 4, 4]
    assert [len(u.items) for u in make_units(_pending({"s1": 1}, runs=("a",)), jobs=2)] == [1]
    assert make_units([], jobs=2) == []


def test_an_episodes_runs_are_adjacent_in_run_order_and_halving_keeps_them_together():
    pending = _pending({"s1": 4, "s2": 3}, runs=("a", "b", "c"))  # run-major, as the runner lists them
    units = make_units(pending, jobs=1)
    for u in units:
        ids = [e.episode_id for _, e in u.items]
        assert ids == sorted(ids, key=lambda i: (i.split("-")[0], int(i.split("-")[1])))  # episodes in order
        for i in set(ids):  # each episode whole in one unit, its runs in the runs' order
            assert [k for k, e in u.items if e.episode_id == i] == ["a", "b", "c"]
    assert sorted(len(u.items) for u in units) == [6, 6, 9]  # s1: 12 pairs -> 6 + 6; s2: 9 whole
    # one episode's runs alone: halved in the middle all the same
    assert [len(u.items) for u in make_units(_pending({"s1": 1}, runs=tuple("abcde")), jobs=1)] == [2, 2, 1]
