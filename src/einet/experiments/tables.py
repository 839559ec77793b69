"""Tables as Markdown and CSV, and the AR@x curve of Fig. 3, written atomically into the report folder."""

from __future__ import annotations

import csv
import io
from pathlib import Path

from ..io import write_bytes
from ..io.figures import pyplot, save_figure


def recall(result: dict, location: str, n: int) -> float | None:
    value = result["locations"].get(location, {}).get("recall_at", {}).get(str(n))
    return None if value is None else float(value)


def cell(value: float | None) -> str:
    return "-" if value is None else f"{value:.1f}"


def write_table(folder: Path, name: str, title: str, header: list[str], rows: list[list[str]],
                notes: list[str]) -> str:
    """FOLDER/<name>.md and .csv; returns the Markdown."""
    lines = [f"### {title}", "", "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    lines += [""] + [f"- {n}" for n in notes]
    markdown = "\n".join(lines) + "\n"
    write_bytes(folder / f"{name}.md", markdown.encode())
    buf = io.StringIO()
    writer = csv.writer(buf)
    writer.writerow(header)
    writer.writerows(rows)
    write_bytes(folder / f"{name}.csv", buf.getvalue().encode())
    return markdown


def curve_figure(curves: dict[str, list[float]], title: str, out: Path) -> Path:
    """AR@x for x = 1..N, one line per method (the paper's Fig. 3)."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 4))
    for name, values in curves.items():
        ax.plot(range(1, len(values) + 1), values, marker="o", markersize=3, label=name)
    ax.set_xlabel("N (top-N retrievals)")
    ax.set_ylabel("AR@N (%)")
    ax.set_ylim(0, 100)
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    return save_figure(fig, out)
