"""The whole report of a synthetic run: every section, every file, escaping, the CLI."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from cpartnr.errors import InputFileError, UnknownNameError
from cpartnr.report import build_report
from cpartnr.report.doc import Para, Section, Table
from cpartnr.report.render import md_cell, md_table, render_html
from cpartnr.report.timeline import build_timeline
from tests.report.synthetic import write_synthetic_run

SECTIONS = (
    "overview",
    "table1",
    "figure3",
    "oracle-gap",
    "communication",
    "timeline",
    "paper",
    "method",
)
TABLES = (
    "table1",
    "figure3",
    "oracle_gap",
    "oracle_gap_episodes",
    "communication_by_condition",
    "communication_by_category",
    "dialogue_length",
    "paper_directions",
)


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> Path:
    run = write_synthetic_run(
        tmp_path_factory.mktemp("run") / "syn",
        n_episodes=24,
        errors=[(3, "opaque"), (7, "binary")],
        events_for=[4, 5],
        message_text="<script>alert(1)</script> | & done",
    )
    return build_report(run, episode="syn_0004")


def test_every_section_and_file(report: Path) -> None:
    out = report.parent
    assert report.name == "report.html" and out.name == "report"
    html = report.read_text()
    md = (out / "report.md").read_text()
    for section in SECTIONS:
        assert f'<section id="{section}">' in html
    for title in (
        "## Table 1",
        "## Figure 3",
        "## Oracle gap",
        "## Communication",
        "## Episode timeline",
        "## The paper side by side",
    ):
        assert title in md
    for name in TABLES:
        assert (out / "tables" / f"{name}.csv").stat().st_size > 0
    for fig in ("figure3", "oracle_gap", "dialogue_length", "timeline"):
        assert (out / "figures" / f"{fig}.png").read_bytes()[:4] == b"\x89PNG"
        assert b"<svg" in (out / "figures" / f"{fig}.svg").read_bytes()[:500]
        assert f'id="fig-{fig}"' in html
    assert "2 episode runs ended with status: error" in md


def test_html_is_self_contained_and_escaped(report: Path) -> None:
    html = report.read_text()
    assert "<script" not in html
    assert "&lt;script&gt;alert(1)&lt;/script&gt; | &amp; done" in html
    assert 'src="data:image/png;base64,' in html
    assert "http://" not in html and "https://" not in html
    assert "Content-Security-Policy" in html


def test_markdown_table1_has_the_oracle_row(report: Path) -> None:
    md = (report.parent / "report.md").read_text()
    table = md.split("## Table 1", 1)[1].split("\n\n")[2].splitlines()
    assert table[0].startswith("| Agents | Condition | n | Sim steps")
    assert table[-2].startswith("| oracle | best plan |")
    assert table[-1].startswith("| oracle | lower bound |")
    assert "&lt;script>alert(1)&lt;/script> \\| & done" in md
    assert "<script" not in md


def test_markdown_cells_are_one_line_and_safe() -> None:
    assert md_cell("a|b\nc") == "a\\|b c"
    assert md_cell("<0.001 <b> &amp; & x") == "<0.001 &lt;b> &amp;amp; & x"
    text = md_table(Table(["h|1", "h2"], [["x", "y"]]))
    assert text.splitlines() == ["| h\\|1 | h2 |", "|---|---|", "| x | y |"]


def test_html_autoescapes_every_text() -> None:
    page = render_html(
        "<i>t</i>", [Section("s", "<b>x</b>", [Para("<img src=x onerror=alert(1)>")])]
    )
    assert "<img src=x" not in page and "&lt;img src=x onerror=alert(1)&gt;" in page
    assert "<title>&lt;i&gt;t&lt;/i&gt;</title>" in page


def test_unknown_episode_and_missing_logs(tmp_path: Path) -> None:
    run = write_synthetic_run(tmp_path / "r", n_episodes=8, events_for=[1])
    with pytest.raises(UnknownNameError, match="syn_9999"):
        build_report(run, episode="syn_9999", paper=False)
    with pytest.raises(InputFileError, match="no event log of episode syn_0002"):
        build_report(run, episode="syn_0002", paper=False)


def test_without_logs_or_oracle_the_sections_say_so(tmp_path: Path) -> None:
    run = write_synthetic_run(tmp_path / "r", n_episodes=8, oracle=False)
    out = build_report(run, tmp_path / "out", paper=False)
    html = out.read_text()
    assert out == tmp_path / "out" / "report.html"
    assert 'id="fig-timeline"' not in html and 'id="paper"' not in html
    assert "This run saved no event logs" in html
    assert "No oracle results in this run" in html


def test_vs_adds_a_comparison(tmp_path: Path) -> None:
    a = write_synthetic_run(tmp_path / "a", n_episodes=8)
    b = write_synthetic_run(tmp_path / "b", n_episodes=8, conditions=("no_message", "opaque"))
    html = build_report(a, vs=b, paper=False).read_text()
    assert '<section id="comparison">' in html
    cmp = (a / "report" / "tables" / "comparison.csv").read_text().splitlines()
    assert len(cmp) == 1 + 3  # no_message, opaque, oracle


def test_an_empty_results_file_is_an_input_error(tmp_path: Path) -> None:
    (tmp_path / "r").mkdir()
    (tmp_path / "r" / "results.jsonl").write_text("")
    with pytest.raises(InputFileError, match="holds no result lines"):
        build_report(tmp_path / "r")


def test_timeline_pairs_actions_and_moves_delayed_deliveries() -> None:
    events = [
        {
            "kind": "action_started",
            "step": 0,
            "agent": "agent_0",
            "action": "Navigate[x]",
            "duration": 30,
        },
        {
            "kind": "action_started",
            "step": 0,
            "agent": "agent_1",
            "action": "Wait[]",
            "duration": 600,
        },
        {
            "kind": "action_ended",
            "step": 30,
            "agent": "agent_0",
            "action": "Navigate[x]",
            "result": "ok",
            "success": True,
        },
        {
            "kind": "message_sent",
            "step": 31,
            "sender": "agent_0",
            "text": "hi",
            "feedback": "Message delivered.",
            "delivered_to": ["agent_1"],
            "reason": "delivered",
        },
        {
            "kind": "message_delivered",
            "step": 36,
            "recipient": "agent_1",
            "sender": "agent_0",
            "text": "hi",
        },
        {
            "kind": "message_sent",
            "step": 40,
            "sender": "agent_0",
            "text": "yo",
            "feedback": "Message failed.",
            "delivered_to": [],
            "reason": "out_of_range",
        },
        {"kind": "agent_woken", "step": 36, "agent": "agent_1"},
    ]
    tl = build_timeline(events, "e", "binary")
    assert [(b.agent, b.start, b.end, b.success) for b in tl.bars] == [
        ("agent_0", 0, 30, True),
        ("agent_1", 0, 600, None),  # never ended: drawn for its planned duration
    ]
    first, second = tl.messages
    assert (first.arrows[0].delivered, first.arrows[0].end) == (True, 36)
    assert (second.arrows[0].recipient, second.arrows[0].delivered) == ("agent_1", False)
    assert second.arrows[0].reason == "out_of_range"
    assert tl.end_step == 600 and tl.marks[0].kind == "woken"


def test_cli_writes_the_report_and_maps_errors(tmp_path: Path) -> None:
    run = write_synthetic_run(tmp_path / "r", n_episodes=6)
    ok = subprocess.run(
        [
            sys.executable,
            "-m",
            "cpartnr",
            "report",
            str(run),
            "--no-paper",
            "--out",
            str(tmp_path / "o"),
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert ok.returncode == 0, ok.stderr
    assert f"report: {tmp_path / 'o' / 'report.html'}" in ok.stdout
    bad = subprocess.run(
        [sys.executable, "-m", "cpartnr", "report", str(tmp_path / "missing")],
        capture_output=True,
        text=True,
        check=False,
    )
    assert bad.returncode == 2
    assert bad.stderr.strip() == f"error: {tmp_path / 'missing'}: no such run directory"


@pytest.mark.parametrize(
    ("conditions", "oracle", "present", "absent"),
    [
        ((), True, ["table1", "paper"], ["fig-figure3", "fig-oracle_gap"]),
        (("no_message",), True, ["fig-oracle_gap"], ["fig-figure3", "fig-dialogue_length"]),
        (("opaque",), False, ["fig-dialogue_length"], ["fig-figure3", "fig-oracle_gap"]),
    ],
)
def test_partial_runs_still_give_a_report(
    tmp_path: Path,
    conditions: tuple[str, ...],
    oracle: bool,
    present: list[str],
    absent: list[str],
) -> None:
    run = write_synthetic_run(tmp_path / "r", n_episodes=5, conditions=conditions, oracle=oracle)
    html = build_report(run).read_text()
    for anchor in present:
        assert f'id="{anchor}"' in html
    for anchor in absent:
        assert f'id="{anchor}"' not in html
