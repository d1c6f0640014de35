"""Table IV's rows: one controller's counted step on one robot, as CSV fields and as printed text."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from ..paper import TABLE_IV, TABLE_IV_ONLY, PaperFormula
from .counting import OpCount

COLUMNS = (
    "robot",
    "n",
    "controller",
    "multiplications",
    "additions",
    "other_ops",
    "paper_multiplications",
    "paper_additions",
    "divisions",
    "sqrt_trig",
    "paper_method",
    "paper_recursive_lagrangian_multiplications",
    "paper_recursive_lagrangian_additions",
    "paper_dubowsky_desforges_multiplications",
    "paper_dubowsky_desforges_additions",
)
"""CSV columns: ``other_ops`` = divisions + sqrt_trig (square roots and sin/cos calls); ``paper_*``
is Table IV's formula at n for the method named in ``paper_method`` (empty where the paper has none
for this controller); the last four are Table IV's other methods at n, on every row.

After each robot's counted rows comes one reference row per entry of :data:`REFERENCES`: its
``controller`` is the reference's name, its counted columns are empty, and ``paper_*`` and
``paper_method`` hold the published formula at n and its method (not Kim & Shin's)."""

BALAFOUTIS_PATEL_RNEA = PaperFormula("Balafoutis-Patel RNEA", (93, -108), (81, -100))
"""The best published RNEA for a serial revolute chain: 93n - 108 multiplications, 81n - 100 additions.

Balafoutis & Patel, *Dynamic Analysis of Robot Manipulators: A Cartesian Tensor Approach*, Kluwer,
1991; as tabulated in Featherstone, *Rigid Body Dynamics Algorithms*, Springer, 2008, Table 10.1."""

REFERENCES = {"balafoutis-patel-rnea": BALAFOUTIS_PATEL_RNEA}
"""Published counts printed beside ours for scale (row name → formula); not from Kim & Shin 1983."""
REFERENCE_NOTE = (
    "reference = Balafoutis & Patel 1991, best published RNEA alone (Featherstone, RBDA 2008, Table 10.1);"
    " not in Kim & Shin"
)


@dataclass(frozen=True)
class CountRow:
    """The counted operations of one controller's step on one robot.

    Attributes:
        robot: Robot name.
        n: Number of joints.
        controller: A step of :func:`amfc_pin.control.registry.step_names`.
        ops: The counts.
    """

    robot: str
    n: int
    controller: str
    ops: OpCount

    @property
    def paper(self) -> PaperFormula | None:
        """Table IV's formula for this controller, if the paper gives one."""
        return TABLE_IV.get(self.controller)

    def csv_row(self) -> tuple[object, ...]:
        """The row's fields in :data:`COLUMNS` order."""
        paper = self.paper
        pm, pa = paper.at(self.n) if paper else (None, None)
        others = [v for key in TABLE_IV_ONLY for v in TABLE_IV[key].at(self.n)]
        o = self.ops
        return (
            self.robot,
            self.n,
            self.controller,
            o.multiplications,
            o.additions,
            o.other,
            pm,
            pa,
            o.divisions,
            o.sqrt_trig,
            paper.method if paper else None,
            *others,
        )


def reference_row(robot: str, n: int, name: str) -> tuple[object, ...]:
    """The CSV fields of reference ``name`` (:data:`REFERENCES`) at ``robot``'s n, in :data:`COLUMNS` order."""
    formula = REFERENCES[name]
    pm, pa = formula.at(n)
    others = [v for key in TABLE_IV_ONLY for v in TABLE_IV[key].at(n)]
    return (robot, n, name, None, None, None, pm, pa, None, None, formula.method, *others)


def csv_rows(rows: Sequence[CountRow]) -> list[tuple[object, ...]]:
    """The CSV rows: each robot's counted rows, then its reference rows (:func:`reference_row`)."""
    out: list[tuple[object, ...]] = []
    for i, row in enumerate(rows):
        out.append(row.csv_row())
        if i + 1 == len(rows) or rows[i + 1].robot != row.robot:
            out.extend(reference_row(row.robot, row.n, name) for name in REFERENCES)
    return out


def format_table(rows: Sequence[CountRow]) -> str:
    """Rows as text in Table IV's style, Table IV's formula at n beside our counts."""
    head = (
        f"{'robot':<10}{'n':>3}  {'controller':<22}{'mult.':>7}{'add.':>7}{'other':>7}   "
        f"{'Table IV method':<22}{'formula':<21}{'mult.':>7}{'add.':>7}"
    )
    lines = ["Operations per control step, counted by running the code, beside Table IV (Kim & Shin 1983)", head]
    lines.append("-" * len(head))

    def paper_part(formula: PaperFormula, n: int) -> str:
        pm, pa = formula.at(n)
        return f"{formula.method:<22}{formula.text():<21}{pm:>7}{pa:>7}"

    for i, row in enumerate(rows):
        o = row.ops
        ours = f"{row.robot:<10}{row.n:>3}  {row.controller:<22}{o.multiplications:>7}{o.additions:>7}{o.other:>7}   "
        lines.append((ours + paper_part(row.paper, row.n)) if row.paper else ours.rstrip())
        last_of_robot = i + 1 == len(rows) or rows[i + 1].robot != row.robot
        if last_of_robot:
            for key in TABLE_IV_ONLY:
                blank = f"{row.robot:<10}{row.n:>3}  {'(paper only)':<22}{'':>21}   "
                lines.append(blank + paper_part(TABLE_IV[key], row.n))
            for formula in REFERENCES.values():
                blank = f"{row.robot:<10}{row.n:>3}  {'(reference)':<22}{'':>21}   "
                lines.append(blank + paper_part(formula, row.n))
    lines.append("other = divisions + square roots and sin/cos calls (Table IV counts only mult. and add.)")
    if rows:
        lines.append(REFERENCE_NOTE)
    return "\n".join(lines) + "\n"
