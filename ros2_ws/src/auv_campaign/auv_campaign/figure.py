"""The campaign's figure: formation error RMS against dropout, one line per mission / comms
model / fault set (/ optimiser, when the campaign flies more than one), the cells' medians with
their bootstrap 95 % intervals as error bars and their inter-quartile ranges as a band. Drawn
with matplotlib's Agg canvas (no display, no pyplot state)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from auv_campaign.summary import CampaignSummary, Cell

METRIC = 'formation_error_rms_m'


def lines(summary: CampaignSummary, metric: str = METRIC) -> dict[str, list[Cell]]:
    """The cells with a value of ``metric``, by line, each sorted by dropout."""
    out: dict[str, list[Cell]] = {}
    several = len({c.algorithm for c in summary.cells}) > 1
    for c in summary.cells:
        if c.metrics[metric].n:
            out.setdefault(c.label(optimizer=several), []).append(c)
    return {k: sorted(v, key=lambda c: c.dropout) for k, v in out.items()}


def plot(summary: CampaignSummary, path: Path, metric: str = METRIC) -> Path:
    """Draw the campaign's figure of ``metric`` against dropout into ``path`` (PNG); returns it."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.5, 4.5), layout='constrained')
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    drawn = lines(summary, metric)
    for label, cells in drawn.items():
        x = np.array([c.dropout for c in cells])
        s = [c.metrics[metric] for c in cells]
        med, low, high, q25, q75 = (np.array([getattr(v, a) for v in s], dtype=float)
                                    for a in ('median', 'ci_low', 'ci_high', 'q25', 'q75'))
        ns = sorted({v.n for v in s})
        n = f'{ns[0]}' if len(ns) == 1 else f'{ns[0]}-{ns[-1]}'
        bar = ax.errorbar(x, med, yerr=np.stack([med - low, high - med]), marker='o',
                          capsize=4, label=f'{label} (n = {n} a point)')
        ax.fill_between(x, q25, q75, alpha=0.15,
                        color=bar.lines[0].get_color(), linewidth=0)
    if drawn:
        ax.legend(fontsize='small')
    else:
        ax.text(0.5, 0.5, 'no run has a formation error yet\n(the fleet forms 20 s after the '
                'last follower joins its slot)', ha='center', va='center',
                transform=ax.transAxes)
    ax.set_xlabel('dropout probability')
    ax.set_ylabel('formation error RMS [m]')
    ax.set_title(f'{summary.name}: median, bootstrap 95 % interval (bars), IQR (band)',
                 fontsize='medium')
    ax.grid(alpha=0.3)
    fig.savefig(path, dpi=110)
    return path
