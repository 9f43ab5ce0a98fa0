"""Draws docs/state_machine.png: the controller's states and transitions (thesis Fig. 3.8),
in the figure's colours: optimal green, unwanted red, recovery orange, teleop grey.

    python docs/state_machine.py
"""

from pathlib import Path

from matplotlib.figure import Figure
from matplotlib.patches import Ellipse, FancyArrowPatch

STATES = {  # (x, y) on the page
    "IDLE": (0.0, 4.0), "SCANNING": (3.0, 4.0), "READY_TO_MOVE": (6.0, 4.0),
    "MOVING": (6.0, 2.0), "STUCK": (6.0, 0.0), "STOPPED": (3.0, 0.0),
    "GOING_BACK": (3.0, 2.0), "END_OF_EXPERIMENT": (0.0, 2.0), "TELEOP": (9.0, 4.0),
}
GREEN, RED, ORANGE, GREY = "#2e8b3d", "#c0392b", "#e67e22", "#7f8c8d"
A, B = 1.15, 0.375  # the state ellipses' half axes
EDGES = [  # (from, to, cause, colour, arc, label position)
    ("IDLE", "SCANNING", "started / B", GREEN, 0.0, (1.5, 4.25)),
    ("SCANNING", "READY_TO_MOVE", "scan finished (A)", GREEN, 0.0, (4.5, 4.25)),
    ("READY_TO_MOVE", "MOVING", "target confirmed", GREEN, 0.0, (6.85, 3.0)),
    ("MOVING", "SCANNING", "reached /\nreach timeout / Y", GREEN, 0.0, (5.25, 3.3)),
    ("MOVING", "STUCK", "stuck reported", RED, 0.0, (6.75, 1.0)),
    ("STUCK", "STOPPED", "stop confirmed", ORANGE, 0.0, (4.5, 0.25)),
    ("STOPPED", "GOING_BACK", "safe checkpoint\nconfirmed", ORANGE, 0.0, (3.75, 1.0)),
    ("GOING_BACK", "SCANNING", "reached / timeout", ORANGE, 0.0, (3.75, 3.0)),
    ("SCANNING", "END_OF_EXPERIMENT", "max SPs / time /\nNBS done / X", GREEN, 0.0,
     (0.9, 3.4)),
    ("END_OF_EXPERIMENT", "IDLE", "at the start", GREEN, 0.0, (-0.75, 3.0)),
    ("READY_TO_MOVE", "TELEOP", "LT / bumper held\n(from any state)", GREY, -0.35, (7.5, 4.62)),
    ("TELEOP", "READY_TO_MOVE", "released: back to\nthe state it interrupted", GREY, -0.35,
     (7.5, 3.3)),
]


def _rim(centre, towards):
    """The point of the ellipse around `centre` in the direction of `towards`."""
    (x, y), (tx, ty) = centre, towards
    dx, dy = tx - x, ty - y
    t = 1.0 / ((dx / A) ** 2 + (dy / B) ** 2) ** 0.5
    return x + t * dx, y + t * dy


def draw(path: Path) -> None:
    fig = Figure(figsize=(10, 5.2))
    ax = fig.add_axes([0, 0, 1, 1])
    ax.set_xlim(-1.4, 10.4)
    ax.set_ylim(-0.7, 5.0)
    ax.axis("off")
    for name, (x, y) in STATES.items():
        ax.add_patch(Ellipse((x, y), 2 * A, 2 * B, fc="#3b6fb6", ec="none", zorder=2))
        ax.text(x, y, name.replace("_", " "), ha="center", va="center", color="white",
                fontsize=9, fontweight="bold", zorder=3)
    for src, dst, cause, colour, arc, (lx, ly) in EDGES:
        a, b = STATES[src], STATES[dst]
        ax.add_patch(FancyArrowPatch(_rim(a, b), _rim(b, a), connectionstyle=f"arc3,rad={arc}",
                                     arrowstyle="-|>", mutation_scale=14, color=colour, lw=1.6,
                                     shrinkA=2, shrinkB=2, zorder=1))
        ax.text(lx, ly, cause, fontsize=7.5, color=colour, ha="center", va="center", zorder=4)
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    draw(Path(__file__).with_name("state_machine.png"))
