"""Text for LaTeX: the one escaper of every ``tex`` output (score, run and replay tables, ablation
tables)."""

from __future__ import annotations

#: each special character of LaTeX's text mode, and the few symbols our tables print, as LaTeX
_TEX = str.maketrans({"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#", "_": r"\_",
                      "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}",
                      "↑": r"$\uparrow$", "↓": r"$\downarrow$", "–": "--", "Δ": r"$\Delta$"})


def tex_escape(text: str) -> str:
    """``text`` for a LaTeX table cell or caption: every special character escaped (one character at a
    time, so no replacement is escaped again); the direction arrows, the missing-value dash and Δ as LaTeX."""
    return text.translate(_TEX)
