"""Draws docs/bands.png, the image's partition in the main area A0 and the bands A1 and A2
(Chesi et al., Fig. 1), at the paper's 320 x 200 px with bands of 5 px drawn 4 times wider
to be seen: python docs/bands.py."""

from pathlib import Path

from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from drake_vs.results.png import save_png

WIDTH, HEIGHT, BAND = 320, 200, 20  # px; the bands drawn 20 px wide


def bands_figure() -> Figure:
    fig = Figure(figsize=(7.0, 5.0), layout="constrained")
    ax = fig.subplots()
    for inset, colour, label in ((0, "#e8a0a0", "A2, the outer band"), (BAND, "#f3d9a4", "A1, the inner band")):
        ax.add_patch(Rectangle((inset, inset), WIDTH - 2 * inset, HEIGHT - 2 * inset, color=colour, label=label))
    ax.add_patch(Rectangle((2 * BAND, 2 * BAND), WIDTH - 4 * BAND, HEIGHT - 4 * BAND, color="#cfe8cf", label="A0"))
    ax.add_patch(Rectangle((0, 0), WIDTH, HEIGHT, fill=False, edgecolor="black", linewidth=1.5, label="image border"))
    for x, y, text in ((WIDTH / 2, HEIGHT / 2, "every point in A0: S1, full PBVS"),
                       (WIDTH / 2, 1.5 * BAND, "a point in A1: S1 if |r| small, else S2R, S2T or S3"),
                       (WIDTH / 2, 0.5 * BAND, "a point in A2: S3, back off along the optical axis")):  # fmt: skip
        ax.text(x, y, text, ha="center", va="center", fontsize=10)
    ax.set_xlim(-5, WIDTH + 5)
    ax.set_ylim(HEIGHT + 5, -5)  # image rows grow downwards
    ax.set_aspect("equal")
    ax.set_xlabel("u (px)")
    ax.set_ylabel("v (px)")
    fig.suptitle("The image's partition (bands drawn 20 px wide; 5 px in the paper's examples)", fontsize=10)
    fig.legend(loc="outside lower center", ncol=4, fontsize=9)
    return fig


if __name__ == "__main__":
    save_png(bands_figure(), Path(__file__).with_name("bands.png"))
