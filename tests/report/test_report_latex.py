"""LaTeX tables (booktabs, escaped), PDF figures, the configuration folded below Table 1."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from cpartnr.report import build_report
from cpartnr.report.doc import Para, Section, Table
from cpartnr.report.latex import escape, latex_table, table_names
from cpartnr.report.render import render_html, render_markdown, unfold
from tests.report.synthetic import write_synthetic_run


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> Path:
    run = write_synthetic_run(tmp_path_factory.mktemp("run") / "syn_run", n_episodes=12)
    return build_report(run, paper=False)


def test_specials_are_escaped() -> None:
    assert escape("no_message 95% A&B") == r"no\_message 95\% A\&B"
    assert escape("a\\b {x} #1 $2 ~^") == (
        r"a\textbackslash{}b \{x\} \#1 \$2 \textasciitilde{}\textasciicircum{}"
    )
    assert escape("Sim steps↓ 2.06±1.35 Δ <0.001 –") == (
        r"Sim steps$\downarrow$ 2.06$\pm$1.35 $\Delta$ \textless{}0.001 --"
    )
    assert escape("two\nlines") == "two lines"


def test_a_table_is_a_booktabs_float() -> None:
    table = Table(["Agents", "n", "rate"], [["my_kind & co", "12", "50%"]], "Caption_1.")
    text = latex_table(table, "t_1")
    lines = text.splitlines()
    assert r"\begin{tabular}{lrr}" in lines
    assert lines.index(r"\toprule") < lines.index(r"\midrule") < lines.index(r"\bottomrule")
    assert r"Agents & n & rate \\" in lines
    assert r"my\_kind \& co & 12 & 50\% \\" in lines
    assert r"\caption{Caption\_1.}" in lines and r"\label{tab:t\_1}" in lines


def test_the_report_writes_tex_beside_csv_and_pdf_beside_png(report: Path) -> None:
    out = report.parent
    tex = (out / "tables" / "table1.tex").read_text(encoding="utf-8")
    assert tex.isascii()
    assert tex.count(r"\toprule") == tex.count(r"\bottomrule") == 1
    body = tex.split(r"\midrule")[1].split(r"\bottomrule")[0].strip().splitlines()
    assert len(body) == 7  # one agent kind x five conditions, the best plan, the lower bound
    assert all(row.endswith(r"\\") and row.count(" & ") == 11 for row in body)
    assert "no\\_message" in body[0] and "_" not in re.sub(r"\\_", "", tex)
    for name in ("figure3", "configuration", "communication_by_condition"):
        assert (out / "tables" / f"{name}.tex").is_file(), name
    pdf = (out / "figures" / "figure3.pdf").read_bytes()
    assert pdf.startswith(b"%PDF-") and b"CreationDate" not in pdf
    assert "figures/figure3.pdf" in (out / "report.md").read_text()


def test_the_configuration_is_folded_below_table1(report: Path) -> None:
    html = report.read_text(encoding="utf-8")
    table1 = html.split('<section id="table1">')[1].split("</section>")[0]
    details = table1.split("<details>")[1].split("</details>")[0]
    assert "<summary>The run&#39;s configuration (run.json)." in details
    assert details.count("<tr>") == 1 + 4 and "config.split" in details  # the header, 4 rows
    overview = html.split('<section id="overview">')[1].split("</section>")[0]
    assert "config.split" not in overview
    md = (report.parent / "report.md").read_text(encoding="utf-8")
    headings = [line for line in md.splitlines() if line.startswith("## ")]
    assert headings[-1] == "## The run's configuration (run.json)"
    assert "| config.split |" in md.split(headings[-1])[1]
    assert "| config.split |" not in md.split(headings[-1])[0]


def test_unfold_moves_only_folded_tables() -> None:
    folded = Table(["k", "v"], [["a", "1"]], "Settings.", folded=True)
    plain = Table(["x"], [["1"]], "Plain.")
    sections = [Section("s", "S", [Para("p"), plain, folded]), Section("t", "T", [Para("q")])]
    moved = unfold(sections)
    assert [s.title for s in moved] == ["S", "T", "Settings"]
    assert moved[0].blocks == [Para("p"), plain]
    assert not any(b.folded for s in moved for b in s.blocks if isinstance(b, Table))
    assert "<details>" in render_html("r", sections)
    assert "<details>" not in render_markdown("r", sections)
    assert [n for n, _ in table_names(sections)] == ["s", "configuration"]
