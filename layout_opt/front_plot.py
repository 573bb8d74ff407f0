"""The trade-off front as a PNG (matplotlib, Agg): feasible volume against relocation effort.

Every admissible candidate of the run is a grey dot; the front is a staircase through its members,
each named by its candidate id (the id to give `export --candidate`). Optionally a reference front
(e.g. an exhaustive grid's) dashed, and one candidate ringed (the one a bundle exports).
"""

import io

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402

from .pareto import front  # noqa: E402

FRONT_COLOUR = "#1f77b4"
REFERENCE_COLOUR = "#7f7f7f"
HIGHLIGHT_COLOUR = "#d62728"
MAX_NAMED = 30  # front members named at most (evenly spread over the front beyond that)


def _staircase(ax, members, **style) -> None:
    relocations = [c.relocation_m for c in members]
    volumes = [c.volumes["feasible_m3"] for c in members]
    ax.step(relocations, volumes, where="post", **style)


def front_png(candidates, title: str, highlight: int | None = None, reference=None, reference_label: str = "reference") -> bytes:
    """PNG bytes of the front of `candidates` (journal `Candidate`s); `highlight`: a candidate id to ring."""
    members = front(candidates)
    admissible = [c for c in candidates if c.status == "ok" and c.relocation_m is not None]
    fig, ax = plt.subplots(figsize=(8.0, 5.0), dpi=110)
    ax.scatter([c.relocation_m for c in admissible], [c.volumes["feasible_m3"] for c in admissible], s=10, color="#bbbbbb",
               label=f"admissible layouts ({len(admissible)})", zorder=2)
    if reference:
        _staircase(ax, reference, color=REFERENCE_COLOUR, linestyle="--", linewidth=1.2, label=reference_label, zorder=3)
    if members:
        _staircase(ax, members, color=FRONT_COLOUR, linewidth=1.8, label=f"front ({len(members)} layouts)", zorder=4)
        ax.scatter([c.relocation_m for c in members], [c.volumes["feasible_m3"] for c in members], s=28, color=FRONT_COLOUR, zorder=5)
        step = max(1, -(-len(members) // MAX_NAMED))
        for k, c in enumerate(members):
            if k % step == 0 or c.id == highlight:
                ax.annotate(f"#{c.id}", (c.relocation_m, c.volumes["feasible_m3"]), xytext=(4, -11), textcoords="offset points",
                            fontsize=8, color=FRONT_COLOUR, zorder=6)
    chosen = next((c for c in admissible if c.id == highlight), None)
    if chosen is not None:
        ax.scatter([chosen.relocation_m], [chosen.volumes["feasible_m3"]], s=160, facecolors="none", edgecolors=HIGHLIGHT_COLOUR,
                   linewidths=2.0, label=f"this layout (#{chosen.id})", zorder=7)
    ax.set_xlabel("relocation effort [m] (what the lab moves, against the baseline)")
    ax.set_ylabel("feasible volume [m\u00b3]")
    ax.grid(True, color="#dddddd", linewidth=0.6, zorder=0)
    ax.set_axisbelow(True)
    ax.set_title(title, fontsize=11)
    ax.legend(loc="lower right", fontsize=9)
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    plt.close(fig)
    return buffer.getvalue()
