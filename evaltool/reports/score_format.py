"""Formatting a :class:`~evaltool.data.results.ScoreResult` for ``evaltool score --format``.

``json`` and ``csv`` carry fractions in [0, 1] and metres; ``table``, ``md`` and ``tex`` show rates in
percent. Every format names the distance, the DTW and SPL's d0 source, and carries the notes (the
Euclidean lower-bound note among them): ``csv`` on the rows of the metrics it concerns, the per-episode
rows on every row it concerns.
"""

from __future__ import annotations

import csv
import io
import json

from evaltool.data.results import EpisodeResult, ScoreResult, finite_or_none
from evaltool.errors import ConfigError
from evaltool.io.outputs import is_per_episode_jsonl
from evaltool.metrics.provenance import DISTANCE_METRICS, EUCLIDEAN_NOTE
from evaltool.metrics.registry import METRICS

FORMATS = ("table", "json", "csv", "md", "tex")
#: how each format writes a rate (docs/scoring.md says the same)
RATE_SCALE = {"table": "percent", "md": "percent", "tex": "percent", "json": "fraction", "csv": "fraction"}
#: the text fields of a per-episode row (every other field but episode_id is a number or null)
ROW_TEXT_KEYS = ("scene_id", "split", "language", "distance", "d0_source", "dtw", "note")
#: the per-episode file's formats, by the file name's ending (``score --per-episode FILE``)
PER_EPISODE_SUFFIXES = (".jsonl", ".csv")

_LABELS = {"sr": "SR", "spl": "SPL", "ne": "NE", "osr": "OSR", "oracle_ne": "oracle NE", "ndtw": "nDTW",
           "sdtw": "SDTW", "cls": "CLS", "pl": "PL", "steps": "steps", "dtw": "DTW", "d0": "d0"}


def label(name: str) -> str:
    return _LABELS.get(name, name)


def arrow(name: str) -> str:
    return "↑" if METRICS.get(name).higher_is_better else "↓"


def _scaled(name: str, value: float) -> float:
    return value * 100.0 if METRICS.get(name).is_rate else value


def _unit(name: str) -> str:
    spec = METRICS.get(name)
    return "%" if spec.is_rate else ("m" if spec.unit == "m" else "")


def _rows(result: ScoreResult) -> list[tuple[str, str, str, str, str]]:
    rows = []
    for name, value in result.metrics.items():
        lo, hi = result.ci95[name]
        fmt = "{:.2f}"
        rows.append(
            (
                f"{label(name)} {arrow(name)}",
                fmt.format(_scaled(name, value)),
                f"[{fmt.format(_scaled(name, lo))}, {fmt.format(_scaled(name, hi))}]",
                _unit(name),
                str(result.excluded.get(name, 0)),
            )
        )
    return rows


def _header(result: ScoreResult) -> str:
    return (f"{result.episodes} episodes · distance {result.distance} · dtw {result.dtw} · SPL d0 {result.d0}"
            + (" · subset" if result.subset else ""))


def format_table(result: ScoreResult) -> str:
    head = ("metric", "value", "95% CI", "unit", "excluded")
    rows = [head, *_rows(result)]
    widths = [max(len(r[i]) for r in rows) for i in range(len(head))]
    lines = [_header(result)]
    for k, r in enumerate(rows):
        lines.append("  ".join(c.ljust(w) if i in (0, 3) else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths, strict=True))))
        if k == 0:
            lines.append("  ".join("-" * w for w in widths))
    lines.extend(f"note: {n}" for n in result.notes)
    return "\n".join(lines)


def format_json(result: ScoreResult) -> str:
    d = result.to_json_dict()
    d["metrics"] = {k: finite_or_none(v) for k, v in d["metrics"].items()}
    d["ci95"] = {k: [finite_or_none(v) for v in pair] for k, pair in d["ci95"].items()}
    return json.dumps(d, indent=2)


def format_csv(result: ScoreResult) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["metric", "value", "ci95_lo", "ci95_hi", "unit", "higher_is_better", "excluded", "episodes", "distance", "dtw",
                "d0", "note"])
    for name, value in result.metrics.items():
        lo, hi = result.ci95[name]
        spec = METRICS.get(name)
        note = result.distance_note if name in DISTANCE_METRICS and result.distance_note else ""
        w.writerow([name, value, lo, hi, spec.unit, spec.higher_is_better, result.excluded.get(name, 0), result.episodes, result.distance, result.dtw,
                    result.d0 if name == "spl" else "", note])
    return buf.getvalue().rstrip("\n")


def format_md(result: ScoreResult) -> str:
    lines = [f"*{_header(result)}*", "", "| metric | value | 95% CI | unit | excluded |", "|---|---:|---:|---|---:|"]
    lines += [f"| {' | '.join(r)} |" for r in _rows(result)]
    if result.notes:
        lines += ["", *(f"- note: {n}" for n in result.notes)]
    return "\n".join(lines)


_TEX = str.maketrans({"%": r"\%", "_": r"\_", "&": r"\&", "#": r"\#", "$": r"\$", "{": r"\{", "}": r"\}",
                      "\\": r"\textbackslash{}", "^": r"\^{}", "~": r"\~{}",
                      "↑": r"$\uparrow$", "↓": r"$\downarrow$", "–": "--"})


def tex_escape(s: str) -> str:
    """Text for a LaTeX table cell: LaTeX's special characters escaped (one character at a time, so no
    replacement is escaped again); the direction arrows and the missing-value dash as LaTeX."""
    return s.translate(_TEX)


def format_tex(result: ScoreResult) -> str:
    lines = [
        r"\begin{tabular}{lrrl}",
        r"\toprule",
        r"Metric & Value & 95\% CI & Unit \\",
        r"\midrule",
    ]
    for name, value, ci, unit, _ in _rows(result):
        lines.append(f"{tex_escape(name)} & {value} & {ci} & {tex_escape(unit)} \\\\")
    lines.append(r"\bottomrule")
    # the header and the notes as rows under the table: visible where the table is typeset
    for text in (_header(result), *result.notes):
        lines.append(rf"\multicolumn{{4}}{{p{{0.9\linewidth}}}}{{\footnotesize {tex_escape(text)}}} \\")
    lines += [r"\end{tabular}", f"% {tex_escape(_header(result))}"]
    return "\n".join(lines)


def format_result(result: ScoreResult, fmt: str) -> str:
    return {"table": format_table, "json": format_json, "csv": format_csv, "md": format_md, "tex": format_tex}[fmt](result)


def per_episode_jsonl(rows: list[EpisodeResult]) -> str:
    """One JSON object per episode: its metrics (non-finite values are ``null``), what they stand on
    (``distance``, ``d0_source``, ``dtw``) and, where its distances are Euclidean, the lower-bound ``note``."""
    return "".join(json.dumps(_row(r)) + "\n" for r in rows)


def per_episode_csv(rows: list[EpisodeResult]) -> str:
    """The per-episode rows as CSV: ``episode_id``, the grouping keys, the metrics (fractions and metres;
    empty where not finite), what they stand on and the note; one header for every row."""
    dicts = [_row(r) for r in rows]
    head = ["episode_id", *[k for k in ("scene_id", "split", "language") if any(k in d for d in dicts)]]
    head += [k for k in (rows[0].metrics if rows else {})] + [k for k in ("distance", "d0_source", "dtw", "note")]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=head, lineterminator="\n", extrasaction="ignore")
    w.writeheader()
    w.writerows({k: ("" if d.get(k) is None else d[k]) for k in head} for d in dicts)
    return buf.getvalue()


def per_episode_text(rows: list[EpisodeResult], path) -> str:
    """The per-episode file in the format its name ends with (``.jsonl`` or ``.csv``)."""
    return per_episode_csv(rows) if str(path).lower().endswith(".csv") else per_episode_jsonl(rows)


def check_per_episode_name(path) -> None:
    """A per-episode file name must say its format: ``.jsonl`` or ``.csv``."""
    from pathlib import Path


    if Path(path).suffix.lower() not in PER_EPISODE_SUFFIXES:
        raise ConfigError(f"--per-episode: {Path(path).name!r} names no format: end it in .jsonl (one JSON object "
                          "per episode) or .csv", path=path)


def _row(r: EpisodeResult) -> dict:
    row = {"episode_id": r.episode_id, **r.keys, **{k: finite_or_none(v) for k, v in r.metrics.items()}, **r.sources}
    if r.sources.get("distance") == "euclidean":
        row["note"] = EUCLIDEAN_NOTE
    return row


def is_per_episode_rows(path) -> bool:
    """Whether ``path`` looks like :func:`per_episode_jsonl` or :func:`per_episode_csv` output (a file
    evaltool may replace)."""
    if str(path).lower().endswith(".csv"):
        try:
            with open(path, encoding="utf-8") as fh:
                head = fh.readline().strip().split(",")
        except (OSError, UnicodeDecodeError):
            return False
        return not head or head == [""] or (head[0] == "episode_id" and head[-4:] == ["distance", "d0_source", "dtw", "note"])
    return is_per_episode_jsonl(path, text_keys=ROW_TEXT_KEYS)


def format_grouped(result: ScoreResult, groups: list[tuple[str, ScoreResult]], by: str, fmt: str) -> str:
    """``score --by``: the whole result, then the same table per group (``json``: ``{"by", "all",
    "groups"}``; ``csv``: one table with a leading ``group`` column, ``all`` first)."""
    if fmt == "json":
        doc = {"by": by, "all": json.loads(format_json(result)), "groups": {g: json.loads(format_json(r)) for g, r in groups}}
        return json.dumps(doc, indent=2)
    if fmt == "csv":
        lines = []
        for i, (name, r) in enumerate([("all", result), *groups]):
            body = format_csv(r).splitlines()
            lines += ([f"{by},{body[0]}"] if i == 0 else []) + [f"{_csv_cell(name)},{line}" for line in body[1:]]
        return "\n".join(lines)
    parts = [format_result(result, fmt)]
    for name, r in groups:
        title = f"{by} {name} ({r.episodes} episodes)"
        head = {"table": f"\n== {title}", "md": f"\n### {title}\n", "tex": f"\n% {tex_escape(title)}"}[fmt]
        parts.append(head + "\n" + format_result(r, fmt))
    return "\n".join(parts)


def _csv_cell(text: str) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="").writerow([text])
    return buf.getvalue()
