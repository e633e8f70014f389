"""A PNG per ablation table: each row's value with its 95% CI bar, the paper's value marked."""

from __future__ import annotations

from pathlib import Path

from evaltool.reports.ablation import metric_info, metric_label, paper_ran


def plot_table(report, path: str | Path) -> None:
    """One panel per (split, metric) of ``report`` (a :class:`~evaltool.reports.ablation.TableReport`)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt


    legend = report.legend()
    ticks = [f"{r} [{legend.marks(report.row_stand_ins(r))}]" if legend else r for r in report.rows]
    foot = [*legend.lines(), *sorted({f"not measurable: {why}" for _, _, why in report.unmeasurable()})]

    panels = [(s, m) for s, ms in report.splits for m in ms]
    fig, axes = plt.subplots(1, len(panels), figsize=(2.2 + 1.9 * len(panels),
                                                      0.5 + 0.42 * len(report.rows) + 1.2 + 0.16 * len(foot)), squeeze=False)
    ys = list(range(len(report.rows)))[::-1]
    for ax, (split, m) in zip(axes[0], panels, strict=True):
        _, rate, higher = metric_info(m)
        k = 100.0 if rate else 1.0
        for y, r in zip(ys, report.rows, strict=True):
            c = report.cells[(r, split)]
            if c.unmeasurable:
                ax.text(0.02, y, "not measurable", transform=ax.get_yaxis_transform(), va="center", fontsize=7,
                        color="grey")
            elif c.run is not None and c.values.get(m) is not None:
                v = c.values[m] * k
                ci = c.ci95.get(m)
                err = [[v - ci[0] * k], [ci[1] * k - v]] if ci else None
                ax.errorbar([v], [y], xerr=err, fmt="o", color="tab:blue" if r != report.default else "tab:green",
                            capsize=3, label="ours (95% CI)")
            elif c.run is None:
                ax.text(0.02, y, "missing", transform=ax.get_yaxis_transform(), va="center", fontsize=7, color="grey")
            if m in c.paper:
                ax.plot([c.paper[m] * k], [y], marker="x", color="tab:red", linestyle="none",
                        label=f"paper ({paper_ran(split)}, reported)")
        ax.set_title(f"{metric_label(m)} {'↑' if higher else '↓'}" + (f"\n{split}" if len(report.splits) > 1 else ""), fontsize=9)
        ax.set_xlabel("%" if rate else "m", fontsize=8)
        ax.set_ylim(-0.7, len(report.rows) - 0.3)
        if rate:
            ax.set_xlim(-3, 103)
        ax.set_yticks(ys)
        ax.set_yticklabels(ticks if ax is axes[0][0] else [""] * len(ys), fontsize=8)
        ax.grid(axis="x", alpha=0.3)
    handles, labels = [], []
    for ax in axes[0]:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    h = fig.get_figheight()
    low = (0.35 + 0.16 * len(foot)) / h  # the figure's share under the panels: the legends
    if handles:
        fig.legend(handles, labels, loc="lower center", ncol=len(handles), fontsize=8, frameon=False,
                   bbox_to_anchor=(0.5, 0.16 * len(foot) / h))
    for i, line in enumerate(foot):  # the stand-ins of the [markers] beside the row names
        fig.text(0.01, (0.16 * (len(foot) - 1 - i) + 0.04) / h, line[:180], fontsize=6, ha="left", va="bottom")
    fig.suptitle(report.title, fontsize=10)
    fig.tight_layout(rect=(0, low, 1, 0.95))
    fig.savefig(path, dpi=110)
    plt.close(fig)
