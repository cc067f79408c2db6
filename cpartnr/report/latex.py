r"""The report's tables as LaTeX (booktabs), for a paper: ``tables/<name>.tex``.

Each file is one ``table`` float with ``\toprule``/``\midrule``/``\bottomrule``
(``\usepackage{booktabs}``); every cell is escaped, so a task text or an agent kind with
``_``, ``%`` or ``&`` cannot break the document. The few non-ASCII signs the report
prints become their LaTeX commands, so the files compile with pdfLaTeX too.
"""

from __future__ import annotations

import re
from pathlib import Path

from cpartnr.io import write_atomic
from cpartnr.report.doc import Section, Table

_ESCAPES = {
    "\\": r"\textbackslash{}",
    "&": r"\&",
    "%": r"\%",
    "$": r"\$",
    "#": r"\#",
    "_": r"\_",
    "{": r"\{",
    "}": r"\}",
    "~": r"\textasciitilde{}",
    "^": r"\textasciicircum{}",
    "<": r"\textless{}",
    ">": r"\textgreater{}",
    "↑": r"$\uparrow$",
    "↓": r"$\downarrow$",
    "±": r"$\pm$",
    "–": "--",
    "—": "---",
    "Δ": r"$\Delta$",
    "≤": r"$\leq$",
    "≥": r"$\geq$",
    "×": r"$\times$",
    "…": r"\dots{}",
}
_SPECIAL = re.compile("|".join(re.escape(c) for c in _ESCAPES))
_NUMERIC = re.compile(r"^[-+–]?[\d.,]+%?(\s|$)|^–$|^<0\.001$")


def escape(text: object) -> str:
    """A text as LaTeX source: specials escaped, one line."""
    flat = " ".join(str(text).split())
    return _SPECIAL.sub(lambda m: _ESCAPES[m.group(0)], flat)


def _align(table: Table) -> str:
    """``r`` for columns whose cells all start with a number (or are empty), else ``l``."""
    cols = []
    for i in range(len(table.headers)):
        cells = [row[i] for row in table.rows if i < len(row)]
        numeric = bool(cells) and all(_NUMERIC.match(c.strip()) for c in cells)
        cols.append("r" if numeric else "l")
    return "".join(cols)


def latex_table(table: Table, label: str) -> str:
    """One table as a booktabs ``table`` float labelled ``tab:<label>``."""
    lines = [
        r"% Needs \usepackage{booktabs}. Written by cpartnr report.",
        r"\begin{table}[htbp]",
        r"\centering",
    ]
    if table.caption:
        lines.append(rf"\caption{{{escape(table.caption)}}}")
    lines.append(rf"\label{{tab:{escape(label)}}}")
    lines.append(rf"\begin{{tabular}}{{{_align(table)}}}")
    lines.append(r"\toprule")
    lines.append(" & ".join(escape(h) for h in table.headers) + r" \\")
    lines.append(r"\midrule")
    lines.extend(" & ".join(escape(c) for c in row) + r" \\" for row in table.rows)
    lines.append(r"\bottomrule")
    lines.append(r"\end{tabular}")
    lines.append(r"\end{table}")
    return "\n".join(lines) + "\n"


def table_names(sections: list[Section]) -> list[tuple[str, Table]]:
    """Every table of the report with its file name: its CSV's, else its section's id."""
    out: list[tuple[str, Table]] = []
    used: set[str] = set()
    for section in sections:
        for block in section.blocks:
            if not isinstance(block, Table):
                continue
            name = Path(block.csv).stem if block.csv else section.id
            if block.folded and not block.csv:
                name = "configuration"
            base, n = name, 2
            while name in used:
                name, n = f"{base}_{n}", n + 1
            used.add(name)
            out.append((name, block))
    return out


def write_latex(sections: list[Section], out: Path) -> list[Path]:
    """Write ``tables/<name>.tex`` for every table of the report; return the paths."""
    folder = out / "tables"
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, table in table_names(sections):
        path = folder / f"{name}.tex"
        write_atomic(path, latex_table(table, name))
        paths.append(path)
    return paths
