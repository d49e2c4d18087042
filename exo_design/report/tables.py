"""The model's reference tables: the constants of Tables 1-2, and each form at reference states.

These are what ``make report`` writes while the full report is being built, and what the model
notebook shows. Every number here is computed by the package from the shipped data; nothing is
copied from the notes.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..fmt import fmt
from ..io import atomic_write_json, atomic_write_text
from ..parameters import ParameterSet, load_parameters

__all__ = [
    "Table",
    "REFERENCE_STATES",
    "constants_table",
    "reference_table",
    "torus_table",
    "model_tables",
    "write_model_tables",
]

#: Reference states of MODEL_NOTES section 3 and 5: name -> (q in rad, qd in rad/s).
REFERENCE_STATES: dict[str, tuple[tuple[float, ...], tuple[float, ...]]] = {
    "q = 0": ((0.0,) * 5, (0.0,) * 5),
    "test point": ((0.5, 0.4, -0.9, 0.6, -0.7), (0.3, -0.2, 0.5, 0.1, -0.4)),
}


@dataclass(frozen=True)
class Table:
    """A titled table of strings and numbers.

    Attributes
    ----------
    title : str
        Caption.
    columns : tuple of str
        Column headers.
    rows : tuple of tuple
        Cells (str, float or None).
    """

    title: str
    columns: tuple[str, ...]
    rows: tuple[tuple[Any, ...], ...]

    def to_markdown(self, digits: int = 6) -> str:
        """The table as GitHub-flavoured Markdown, numbers to ``digits`` significant digits."""

        def cell(v: Any) -> str:
            if v is None:
                return "-"
            if isinstance(v, float):
                return fmt(v, digits=digits)
            return str(v).replace("|", "\\|")

        lines = [f"**{self.title}**", "", "| " + " | ".join(self.columns) + " |"]
        lines.append("|" + "|".join("---" for _ in self.columns) + "|")
        lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in self.rows]
        return "\n".join(lines) + "\n"

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict: title, columns and rows as records."""
        return {"title": self.title, "columns": list(self.columns), "rows": [list(r) for r in self.rows]}


def constants_table(corrected: ParameterSet | None = None) -> Table:
    """Tables 1 and 2: what the paper prints beside the corrected value and its tolerance."""
    params = corrected if corrected is not None else load_parameters()
    rows = []
    for name in params.names:
        c = params.info[name]
        rows.append((name, c.printed, c.value, c.tolerance, c.unit, c.akb, c.note))
    return Table(
        title="Explicit constants: printed (Kang & Wang 2013, Tables 1-2) against corrected (AKB 1986)",
        columns=("name", "printed", "corrected", "tolerance", "unit", "AKB name", "note"),
        rows=tuple(rows),
    )


def reference_table(forms: Sequence[str] = ("full", "paper", "printed")) -> Table:
    """Each form's M, G and C qd at the reference states (their default parameter sets)."""
    from ..model import build_model

    rows: list[tuple[Any, ...]] = []
    for form in forms:
        model = build_model(form)
        for label, (q, qd) in REFERENCE_STATES.items():
            M = model.inertia(q)
            G = model.gravload(q)
            h = model.coriolis(q, qd) @ np.asarray(qd)
            for (i, j) in ((0, 0), (0, 1), (0, 2), (0, 3), (1, 1), (1, 2), (2, 2), (2, 4), (3, 3), (4, 4)):
                rows.append((form, label, f"M{i + 1}{j + 1}", float(M[i, j]), "kg m^2"))
            for i in range(5):
                rows.append((form, label, f"G{i + 1}", float(G[i]), "N m"))
            if label != "q = 0":
                for i in range(5):
                    rows.append((form, label, f"(C qd){i + 1}", float(h[i]), "N m"))
    return Table(
        title="Model forms at the reference states (q = 0, and q = (0.5, 0.4, -0.9, 0.6, -0.7) rad, "
        "qd = (0.3, -0.2, 0.5, 0.1, -0.4) rad/s)",
        columns=("form", "state", "entry", "value", "unit"),
        rows=tuple(rows),
    )


def torus_table(forms: Sequence[str] = ("full", "paper", "printed"), n_grid: int = 73) -> Table:
    """Smallest and largest eigenvalue of M over a grid of the (q2, q3) torus (q1 = q4 = q5 = 0)
    and over the whole wrist (q2, ..., q5 on a coarser grid), per form."""
    rows: list[tuple[Any, ...]] = []
    from ..model import build_model

    grid = np.linspace(-np.pi, np.pi, n_grid)
    for form in forms:
        model = build_model(form)
        g2, g3 = np.meshgrid(grid, grid, indexing="ij")
        q = np.zeros((*g2.shape, 5))
        q[..., 1], q[..., 2] = g2, g3
        M = model.inertia(q)
        ev = np.linalg.eigvalsh(M)
        arm = np.linalg.eigvalsh(M[..., :3, :3])
        k = np.unravel_index(np.argmin(arm[..., 0]), arm.shape[:-1])
        coarse = np.linspace(-np.pi, np.pi, max(9, n_grid // 4))
        mesh = np.stack(np.meshgrid(coarse, coarse, coarse, coarse, indexing="ij"), axis=-1)
        qw = np.concatenate([np.zeros((*mesh.shape[:-1], 1)), mesh], axis=-1)
        evw = np.linalg.eigvalsh(model.inertia(qw))
        rows.append((
            form,
            float(ev[..., 0].min()),
            float(ev[..., -1].max()),
            float(arm[..., 0].min()),
            f"q2 = {g2[k]:.3f}, q3 = {g3[k]:.3f}",
            float(arm[..., -1].max()),
            float(evw[..., 0].min()),
        ))  # fmt: skip
    return Table(
        title=f"Eigenvalues of M (kg m^2) over the (q2, q3) torus ({n_grid} x {n_grid} grid) and over (q2..q5)",
        columns=("form", "min eig", "max eig", "arm block (q1-q3) min", "where", "arm block max",
                 "min eig, wrist free"),
        rows=tuple(rows),
    )


def model_tables(n_grid: int = 73) -> list[Table]:
    """All reference tables of the model, in report order."""
    return [constants_table(), reference_table(), torus_table(n_grid=n_grid)]


def write_model_tables(out_dir: str | Path, n_grid: int = 73) -> list[Path]:
    """Write the reference tables as ``model_tables.md`` and ``model_tables.json`` (atomically)."""
    out = Path(out_dir)
    tables = model_tables(n_grid=n_grid)
    md = "# exo_design: model reference tables\n\n" + "\n".join(t.to_markdown() for t in tables)
    return [
        atomic_write_text(out / "model_tables.md", md),
        atomic_write_json(out / "model_tables.json", [t.to_dict() for t in tables]),
    ]
