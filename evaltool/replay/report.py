"""The comparison table of a replay: one row per strategy (terminal, Markdown, CSV, LaTeX or JSON).

Columns marked ``(OL)`` are open-loop numbers: the path is the logged one, not the strategy's.
"""

from __future__ import annotations

import csv
import io
import json

from evaltool.errors import ConfigError
from evaltool.replay.run import ReplayResult, _plain
from evaltool.reports.score_format import tex_escape

FORMATS = ("table", "md", "csv", "tex", "json")

#: (aggregate key, header, kind) per column; kind: n = count, p = share in %, f = float, s = seconds, m = metres
COLUMNS = (
    ("episodes", "episodes", "n"),
    ("decisions", "decisions", "n"),
    ("agree_by_candidate", "agree cand. % (OL)", "p"),
    ("agree_by_target", "agree target % (OL)", "p"),
    ("diverged_episodes", "diverged ep. (OL)", "n"),
    ("first_divergence_median", "1st div. median (OL)", "n"),
    ("trigger_precision", "trigger P % (OL)", "p"),
    ("trigger_recall", "trigger R % (OL)", "p"),
    ("triggers_fired", "triggers", "n"),
    ("localization_error_median", "loc. err. median m", "m"),
    ("never_localized_share", "never localized %", "p"),
    ("segmentation_calls", "seg. calls", "n"),
    ("segmentation_mpx", "seg. Mpx", "f"),
    ("segmentation_seconds", "seg. s", "s"),
    ("frames_per_s", "frames/s", "f"),
)


def _values(agg: dict) -> dict:
    return {**agg, "triggers_fired": agg["triggers"]["triggers"], "segmentation_mpx": agg["segmentation_pixels"] / 1e6}


def _cell(v, kind: str) -> str:
    if v is None:
        return "-"
    if kind == "n":
        return str(int(v))
    if kind == "p":
        return f"{100 * v:.1f}"
    if kind == "s":
        return f"{v:.3f}"
    if kind == "m":
        return f"{v:.2f}"
    return f"{v:.1f}"


def format_replay(result: ReplayResult, fmt: str = "table", *, title: str = "") -> str:
    """The strategies side by side, with the open-loop note, stand-ins, no-truth and truncation notes."""
    if fmt not in FORMATS:
        raise ConfigError(f"unknown format {fmt!r}; valid: {', '.join(FORMATS)}")
    if fmt == "json":
        return json.dumps(result.to_json(), indent=1, allow_nan=False, default=_plain)
    head = ["strategy"] + [c[1] for c in COLUMNS]
    def cell(agg: dict, key: str, kind: str) -> str:
        text = _cell(_values(agg).get(key), kind)
        ci = (agg.get("trigger_ci95") or {}).get(key)
        if ci and ci[0] is not None and fmt != "csv":
            text += f" [{100 * ci[0]:.0f}, {100 * ci[1]:.0f}]"
        return text

    body = [[label] + [cell(agg, k, kind) for k, _, kind in COLUMNS] for label, agg in result.aggregates.items()]
    notes = ([title] if title else []) + ["(OL) = open loop; trigger P/R with an episode-bootstrap 95 % interval"] + result.notes
    if fmt == "csv":
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["strategy", *[k for k, _, _ in COLUMNS]])
        for label, agg in result.aggregates.items():
            w.writerow([label, *[_values(agg).get(k) for k, _, _ in COLUMNS]])
        return buf.getvalue().rstrip("\n")
    if fmt == "tex":
        lines = [r"\begin{tabular}{l" + "r" * (len(head) - 1) + "}", r"\toprule", " & ".join(tex_escape(h) for h in head) + r" \\",
                 r"\midrule"]
        lines += [" & ".join(tex_escape(c) for c in row) + r" \\" for row in body]
        return "\n".join(lines + [r"\bottomrule", r"\end{tabular}"] + [f"% {tex_escape(n)}" for n in notes])
    if fmt == "md":
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)] + ["| " + " | ".join(r) + " |" for r in body]
        return "\n".join(lines + [""] + [f"*{n}*" for n in notes])
    widths = [max(len(x) for x in col) for col in zip(head, *body, strict=True)]
    lines = ["  ".join(c.ljust(w) for c, w in zip(head, widths, strict=True)), "  ".join("-" * w for w in widths)]
    lines += ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)) for r in body]
    return "\n".join(lines + notes)
