"""The reports of an ablation session under ``<out>/``:

```
tables/<table>.md | .csv | .tex    the table (values, 95% CIs, n, paper column, tests vs the default)
tables/<table>.failures.csv        the failure breakdown per row
tables/<table>.png                 values with CI bars, the paper's values marked
tables/<table>.example.png         the default row's first episode: the BEV at up to 4 of its decisions
README.md                          index of tables and figures, what each stand-in means
ablate.json                        the session: cells -> run folders, MISSING reasons, timing, the
                                   executor's report (Ray: nodes, dead nodes, retried units), and
                                   ``files``: every report file a session wrote under ``<out>/``
run_dirs.txt                       every run folder of the session, one per line (for ``evaltool regress``)
```

A report file that exists and that no session wrote (not in ``ablate.json``'s lists) is never
replaced without ``overwrite`` (:func:`check_reports`, before any run starts).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from evaltool.ablate.examples import example_bevs
from evaltool.ablate.suite import Missing, row_mapping
from evaltool.errors import EvaltoolError
from evaltool.io.files import write_atomic
from evaltool.io.outputs import check_folder_outputs
from evaltool.reports.ablation import Cell, build_table
from evaltool.reports.ablation_formats import format_csv, format_failures_csv, format_latex, format_markdown
from evaltool.reports.plots import plot_table
from evaltool.reports.run_data import load_run_data
from evaltool.reports.table_power import table_power

#: what each stand-in means for reading the numbers (matched by a word of the manifest's stand-in text)
STAND_IN_MEANING = {
    "semantics: none": "no grounding at all in these runs (scope none): rows that differ only in semantic settings "
                       "cannot differ here",
    "log replay": "decisions replayed from a recorded run, not made again",
    "annotated": "the gold sub-instruction decomposition replaces the instruction manager",
    "policy: reference": "the reference policy drives the simulator's shortest path: the executor's upper bound",
    "segment": "oracle segmentation (the simulator's object ids) replaces SAM 3: grounding is perfect where an "
               "object is visible, so localization error comes from depth and clustering only",
    "visibility": "the trigger's visibility judgement is simulated from ground truth: trigger precision/recall "
                  "measure the trigger logic, not a detector",
    "frame recognition": "which instruction landmarks the maker's last k frames show (bearing, apparent size) is "
                         "simulated from the simulator's instance image with seeded misses and look-alike confusions: "
                         "rows measure rules acting on what a VLM could see in E_t, not a VLM's recognition",
    "oracle": "the oracle decision maker knows the geodesic distance to the goal: an upper bound of the geometry "
              "with a perfect chooser, not an agent result",
}


SESSION_FILE = "ablate.json"
_SESSION_NAMES = ("README.md", SESSION_FILE, "run_dirs.txt")
_TABLE_EXTS = ("md", "csv", "tex", "failures.csv", "png", "example.png")


def report_names(tables) -> list[str]:
    """The files (relative to ``<out>``) a session over ``tables`` may write."""
    return [*_SESSION_NAMES, *(f"tables/{t.id}.{ext}" for t in tables for ext in _TABLE_EXTS)]


def written_before(out: str | Path) -> set[str]:
    """The report files (relative) earlier sessions wrote under ``out``: nothing without a session file
    (``ablate.json`` with its ``tables`` and ``runs``), else its ``files``, each table's reports and the
    session's own three files."""
    try:
        doc = json.loads((Path(out) / SESSION_FILE).read_text())
    except (OSError, ValueError):
        return set()
    if not isinstance(doc, dict) or not isinstance(doc.get("tables"), list) or not isinstance(doc.get("runs"), dict):
        return set()
    names = set(_SESSION_NAMES) | {f for f in doc.get("files") or [] if isinstance(f, str)}
    for t in doc["tables"]:
        reports = t.get("reports") if isinstance(t, dict) else None
        names |= {v for v in (reports or {}).values() if isinstance(v, str)} if isinstance(reports, dict) else set()
    return names


def check_reports(out: str | Path, tables, *, overwrite: bool = False) -> None:
    """Refuse, before any work, a report file in ``out`` that no session wrote (unless ``overwrite``)."""
    before = written_before(out)
    check_folder_outputs(out, report_names(tables), ours=before.__contains__, overwrite=overwrite, what="--out")


def _table_cells(result, table) -> tuple[dict[tuple[str, str], Cell], list[tuple[str, tuple[str, ...]]]]:
    splits = [(s.key, s.metrics) for s in table.splits]
    unmeasured = unmeasured_cells(result, table)
    cells: dict[tuple[str, str], Cell] = {}
    for c in result.cells[table.id]:
        row = next(r for r in table.rows if r.name == c.row)
        cell = Cell(c.row, c.split.key, c.split.metrics, paper=row.paper.get(c.split.key, {}), note=row.note)
        if isinstance(c, Missing):
            cell.missing = c.reason
        else:
            cell.unmeasurable = unmeasured.get((c.row, c.split.key))
            st = result.runs[result.cell_runs[(table.id, c.row, c.split.key)]]
            cell.run = load_run_data(st.out, [e.episode_id for e in st.episodes])
        cells[(c.row, c.split.key)] = cell
    return cells, splits


def _example(result, table, tdir: Path) -> Path | None:
    """The default row's example BEV strip (first split), when that row ran and shows a BEV."""
    key = result.cell_runs.get((table.id, table.default, table.splits[0].key))
    if key is None:
        return None
    try:
        return example_bevs(result.runs[key], tdir / f"{table.id}.example.png")
    except EvaltoolError:
        return None


def _meanings(stand_ins: list[str]) -> list[str]:
    out = []
    for s in stand_ins:
        hits = [m for k, m in STAND_IN_MEANING.items() if k in s.lower()]
        out.append(f"- **{s}**" + (f": {hits[0]}" if hits else ""))
    return out


def _quoted(names) -> str:
    """Row names for a sentence: quoted, since a name may hold a comma ("sparsenav, oracle decisions")."""
    return ", ".join(f'"{n}"' for n in names)


def _shared_runs(result, table):
    """(split, run key, row names in table order, the unread settings these rows set differently)
    per group of this table's rows that are one run."""
    by_name = {r.name: r for r in table.rows}
    for split in table.splits:
        groups: dict[str, list[str]] = {}
        for row in table.rows:
            key = result.cell_runs.get((table.id, row.name, split.key))
            if key is not None:
                groups.setdefault(key, []).append(row.name)
        for key, names in groups.items():
            if len(names) < 2:
                continue
            unread = result.runs[key].policy.unread_config()
            pcs = [row_mapping(table, by_name[n], split).get("policy_config") or {} for n in names]
            differ = {k for k in set().union(*pcs) if len({repr(pc.get(k)) for pc in pcs}) > 1}
            yield split, key, names, {k: v for k, v in unread.items() if k in differ}


def unmeasured_cells(result, table) -> dict[tuple[str, str], str]:
    """(row, split key) -> the cell's "not measurable ..." text, for rows whose run is another row's
    because the settings that make them this row are ones no component of the policy reads
    (``Policy.unread_config``, e.g. the BEV view under a maker that reads no image). Of such a group
    the default row (else the first in table order) keeps its numbers: it is a run of its own config."""
    out = {}
    for split, key, names, unread in _shared_runs(result, table):
        if not unread:
            continue
        keep = table.default if table.default in names else names[0]
        text = result.runs[key].policy.unmeasured_text(unread)
        out.update({(n, split.key): text for n in names if n != keep})
    return out


def shared_run_notes(result, table) -> list[str]:
    """A note per group of this table's rows that are one run (their configs differ only in fields
    no component reads, ``Policy.unread_config``): their numbers are equal by construction."""
    notes = []
    for split, key, names, differing in _shared_runs(result, table):
        # name only the unread settings these rows set differently (all of them if none is told apart)
        unread = differing or result.runs[key].policy.unread_config()
        where = f" ({split.key})" if len(table.splits) > 1 else ""
        if unread:
            by_reason: dict[str, list[str]] = {}
            for k, v in sorted(unread.items()):
                by_reason.setdefault(v, []).append(f"`{k}`")
            why = "; ".join(f"{', '.join(ks)}: {v}" for v, ks in by_reason.items())
            notes.append(f"Rows {_quoted(names)}{where} are one run, equal by construction: they differ only "
                         f"in settings no component of this policy reads ({why}).")
        else:
            notes.append(f"Rows {_quoted(names)}{where} have identical configs: one run.")
    return notes


def depth_stride_notes(result, table) -> list[str]:
    """A note per split where rows set the obstacle map's depth stride instead of its automatic one
    (``SparseNavConfig.depth_stride``): the map then reads fewer (or more) pixels than the camera's
    own rule would, which a reader of the numbers should know."""
    import dataclasses

    notes = []
    for split in table.splits:
        by_stride: dict[tuple[int, int], list[str]] = {}  # (stride, automatic stride) -> rows
        intr = None
        for row in table.rows:
            key = result.cell_runs.get((table.id, row.name, split.key))
            if key is None:
                continue
            st = result.runs[key]
            if not hasattr(st.policy, "map_config"):  # a policy without an obstacle map (reference)
                continue
            pc = st.policy.config
            stride = getattr(pc, "depth_stride", "auto")
            if stride == "auto" or getattr(pc, "map", None) is not None:
                continue
            intr = st.preset.depth_intrinsics
            auto = dataclasses.replace(st.policy.map_config(st.preset), depth_stride="auto").stride_for(intr)
            if int(stride) != auto:
                by_stride.setdefault((int(stride), auto), []).append(row.name)
        for (k, auto), names in sorted(by_stride.items()):
            every = "every depth pixel" if k == 1 else f"every {({2: '2nd', 3: '3rd'}).get(k, f'{k}th')} depth pixel along both axes"
            notes.append(f"{split.key}: the obstacle map reads {every} in rows {_quoted(names)} (`depth_stride: {k}`; "
                         f"the automatic stride for this {intr.width}x{intr.height} camera is {auto}): see "
                         "docs/ablations.md, \"Depth stride\".")
    return notes


def write_reports(result, *, n_boot: int = 2000, examples: bool = True) -> list[Path]:
    """Every table's files, the index README and ablate.json; returns the files written."""
    out = Path(result.out)
    tdir = out / "tables"
    tdir.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    index: list[dict[str, Any]] = []
    all_stand_ins: set[str] = set()
    for table in result.tables:
        cells, splits = _table_cells(result, table)
        rep = build_table(table.id, table.title, table.default, splits, [r.name for r in table.rows], cells,
                          paper_source=table.paper_source, notes=[*table.notes, *shared_run_notes(result, table), *depth_stride_notes(result, table)],
                          n_boot=n_boot)
        result.power[table.id] = table_power(rep)
        files = {
            "md": format_markdown(rep), "csv": format_csv(rep), "tex": format_latex(rep),
            "failures.csv": format_failures_csv(rep),
        }
        for ext, text in files.items():
            p = tdir / f"{table.id}.{ext}"
            write_atomic(p, text)
            written.append(p)
        png = tdir / f"{table.id}.png"
        try:
            plot_table(rep, png)
            written.append(png)
        except ImportError:
            png = None
        example = _example(result, table, tdir) if examples else None
        if example is not None:
            written.append(example)
        all_stand_ins.update(rep.stand_ins())
        index.append({
            "table": table.id, "title": table.title, "file": str(table.path), "default": table.default,
            "reports": {k: f"tables/{table.id}.{k}" for k in files} | ({"png": f"tables/{table.id}.png"} if png else {})
                       | ({"example BEVs": f"tables/{example.name}"} if example else {}),
            "cells": [{"row": c.row, "split": c.split, "run_dir": str(result.run_dirs.get((table.id, c.row, c.split), "")) or None,
                       "missing": c.missing, "episodes": c.n} for c in cells.values()],
        })
    readme = out / "README.md"
    write_atomic(readme, _readme(result, index, sorted(all_stand_ins)))
    written.append(readme)
    session = {
        "tables": index,
        "runs": {k: {"dir": str(st.out), "rows": st.labels, "episodes": len(st.episodes)} for k, st in result.runs.items()},
        "timing": {"seconds": round(result.seconds, 2), "episodes_run": result.episodes_run,
                   "episodes_resumed": result.episodes_resumed, "episodes_per_second": round(result.episodes_per_second, 4),
                   "jobs": result.jobs, "executor": result.executor,
                   "sparse_frames": {"cast": result.frames_cast, "from_cache": result.frames_cached}},
        "executor": result.executor_report,
    }
    written += [out / SESSION_FILE, out / "run_dirs.txt"]
    kept = {n for n in written_before(out) if (out / n).is_file()}
    session["files"] = sorted(kept | {p.relative_to(out).as_posix() for p in written})
    write_atomic(out / SESSION_FILE, json.dumps(session, indent=1) + "\n")
    write_atomic(out / "run_dirs.txt", "".join(f"{st.out}\n" for st in result.runs.values()))
    return written


def _readme(result, index: list[dict[str, Any]], stand_ins: list[str]) -> str:
    lines = ["# Ablation reports", "",
             "Generated by `evaltool ablate` (`make ablations`) from the run folders under `runs/` (per-episode rows). "
             "Every number here was measured by this toolkit on its own benchmarks; the paper columns (headed with what "
             "the paper ran, e.g. `SR, paper (R2R-CE, GPT-5)`) are the SparseNav paper's reported values (a VLM and a "
             "real simulator), shown beside ours, never targets.", "",
             "| table | rows run | missing | files |", "|---|---|---|---|"]
    for t in index:
        ran = sum(1 for c in t["cells"] if not c["missing"])
        miss = sum(1 for c in t["cells"] if c["missing"])
        files = ", ".join(f"[{k}]({v})" for k, v in t["reports"].items())
        lines.append(f"| {t['title']} (`{t['file']}`) | {ran} | {miss} | {files} |")
    lines += ["", "## Stand-ins in these runs and what they mean for reading the numbers", ""]
    lines += _meanings(stand_ins) or ["- none"]
    lines += ["", "## Reading the tables", "",
              "- Each value: the mean over the episodes, with its 95% bootstrap interval (episodes resampled).",
              "- `stand-ins`: each row's markers; the legend under each table gives their texts (below: what they mean).",
              "- \"not measurable with decision maker NAME (reads no image)\": the row's run is another row's, because "
              "the maker reads none of the settings that make the row (BEV view, frame memory); docs/ablations.md says "
              "which command measures them.",
              "- Against the default row: the difference over the same episodes with its paired bootstrap interval, and "
              "a paired test (exact McNemar for SR and OSR, Wilcoxon signed-rank otherwise); 'distinguishable: yes' only "
              "when it rejects at alpha 0.05, 'too few episodes' below 6 episodes, where no paired test can.",
              "- MISSING rows name a registered component that cannot be built here, with the reason (e.g. an extra "
              "not installed); they run once it can (rerun `make ablations`: finished runs are resumed, not repeated).",
              "- Failure breakdown: each episode in the first matching category of success, error, stopped too far "
              "(STOP called >= the success distance away), off the map (no navigable map cell near the agent), stuck "
              "(>= 10 follower stuck/budget outcomes), landmark never grounded, step limit.", "",
              f"Session: {result.episodes_run} episodes run, {result.episodes_resumed} resumed, {result.seconds:.1f} s, "
              f"{result.jobs} jobs ({result.executor})."]
    return "\n".join(lines) + "\n"
