"""The README's benchmark table, made from a bench.json document.

``python -m cpartnr.bench.table bench/results.json`` prints the Markdown that the
``## Benchmarks`` section of README.md holds between its two markers; a test keeps the
README and ``bench/results.json`` in step.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Mapping, Sequence
from pathlib import Path

from cpartnr.jsontypes import as_float, as_list, as_object

BEGIN = "<!-- bench-table:begin -->"
END = "<!-- bench-table:end -->"


def _number(value: float) -> str:
    if value == 0 or 0.01 <= abs(value) < 1e5:
        return f"{value:.3g}" if abs(value) < 100 else f"{value:,.0f}"
    return f"{value:.2e}"


def _verdict(figure: Mapping[str, object]) -> str:
    if figure.get("target") is None:
        return ""
    mark = "met" if figure["met"] else "**missed**"
    return f"{figure['ratio']:.2f} {mark}"


def _row(figure: Mapping[str, object]) -> str:
    target = as_object(figure.get("target"))
    cells = [
        f"{figure['bench']}",
        f"{figure['name']}",
        f"{_number(as_float(figure['median']))} {figure['unit']}",
        f"{_number(as_float(figure['min']))} - {_number(as_float(figure['max']))}",
        str(figure["repeats"]),
        str(target.get("text", "")),
        _verdict(figure),
    ]
    return "| " + " | ".join(cells) + " |"


def markdown(doc: Mapping[str, object], skip: Sequence[str] = ("breakdown_",)) -> str:
    """The machine line and the table of figures (breakdown rows left to bench.json)."""
    m = as_object(doc["machine"])
    head = (
        f"Measured on {m['cpu']} ({m['cores']} cores, {m.get('memory_gib')} GiB), "
        f"Python {m['python']}, commit {m.get('git_commit')}, {m.get('date')}"
        f"{' (quick mode)' if doc.get('quick') else ''}."
    )
    rows = [
        "| bench | figure | median | min - max | repeats | target | ratio |",
        "|---|---|---|---|---|---|---|",
    ]
    figures = [as_object(f) for f in as_list(doc["figures"])]
    rows += [_row(f) for f in figures if not str(f["name"]).startswith(tuple(skip))]
    return "\n".join([head, "", *rows])


def section_table(readme: str) -> str:
    """The text between the table markers of a README (stripped)."""
    start = readme.index(BEGIN) + len(BEGIN)
    return readme[start : readme.index(END, start)].strip()


def main() -> None:
    """Print the table of a bench.json file."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("path", type=Path)
    args = parser.parse_args()
    print(markdown(json.loads(args.path.read_text(encoding="utf-8"))))


if __name__ == "__main__":
    main()
