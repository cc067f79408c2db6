"""The API key never reaches disk or the terminal (issue 28, finding 8).

A server's 401 that quotes the header landed in results.jsonl's ``error`` and on stderr;
``--llm-extra '{"api_key": ...}'`` was written to run.json, report.html, report.md and
configuration.tex. Through the real command line, against a real server on 127.0.0.1.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

from tests import child
from tests.llm.misbehaving import Misbehaving

KEY = "sk-header-0123456789abcdefSECRET"
EXTRA_KEY = "sk-extra-9876543210SECRET"


def cli(
    *args: str, cwd: Path, extra_env: dict[str, str] | None = None
) -> subprocess.CompletedProcess[str]:
    return child.cli(*args, cwd=cwd, timeout=180, env={"OPENAI_API_KEY": KEY, **(extra_env or {})})


def leaks(root: Path) -> list[str]:
    """Every file under ``root`` that holds either secret (or their distinctive part)."""
    found = []
    for path in sorted(root.rglob("*")):
        if path.is_file():
            data = path.read_bytes()
            if b"SECRET" in data or KEY.encode() in data or EXTRA_KEY.encode() in data:
                found.append(str(path.relative_to(root)))
    return found


def test_no_secret_in_any_file_of_a_run_its_report_its_view_or_its_output(
    tmp_path: Path, tiny_split: Path
) -> None:
    out = tmp_path / "run"
    extra = json.dumps({"api_key": EXTRA_KEY, "top_p": 0.9})
    with Misbehaving(answers=["401"]) as server:
        done = cli(
            "run", "--agents", "llm", "--llm", server.url, "--model", "m",
            "--split", str(tiny_split), "--out", str(out), "--limit", "1",
            "--condition", "opaque", "--max-planning-cycles", "2", "--llm-retries", "0",
            "--llm-extra", extra, "--save-events",
            cwd=tmp_path,
        )  # fmt: skip
        quoted = [h.get("Authorization", "") for h in server.seen_headers]
    assert quoted and all(KEY in q for q in quoted)  # the server was sent the key, and quoted it
    assert done.returncode != 0  # every episode failed
    assert "SECRET" not in done.stdout + done.stderr, done.stderr
    lines = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    assert lines and all(r["status"] == "error" and "HTTP 401" in r["error"] for r in lines)
    assert "***" in lines[0]["error"]
    run = json.loads((out / "run.json").read_text())
    assert json.loads(run["config"]["llm"]["extra"]) == {"api_key": "***", "top_p": 0.9}
    report = cli("report", str(out), cwd=tmp_path)
    assert report.returncode == 0, report.stderr
    view = cli("view", str(out), "--out", str(tmp_path / "view.html"), cwd=tmp_path)
    assert "SECRET" not in report.stdout + report.stderr + view.stdout + view.stderr
    assert any(out.rglob("report.md")) and any(out.rglob("*.tex"))
    assert leaks(tmp_path) == []  # run dir, report, tables, view, cache: no secret anywhere


def test_no_secret_in_the_logs_of_a_ray_sweep(tmp_path: Path, tiny_split: Path) -> None:
    """The same sweep on a fresh local Ray: its session folder (every actor's and raylet's
    log) holds neither secret. Ray keeps that folder under ``$RAY_TMPDIR``; a short path of
    its own, because Ray's sockets live there and a socket path has a length limit."""
    import shutil
    import tempfile

    ray_tmp = Path(tempfile.mkdtemp(prefix="rs", dir="/tmp"))
    out = tmp_path / "run"
    extra = json.dumps({"api_key": EXTRA_KEY})
    try:
        with Misbehaving(answers=["401"]) as server:
            done = cli(
                "run", "--agents", "llm", "--llm", server.url, "--model", "m",
                "--split", str(tiny_split), "--out", str(out), "--limit", "1",
                "--condition", "opaque", "--max-planning-cycles", "2", "--llm-retries", "0",
                "--llm-extra", extra, "--save-events", "--executor", "ray", "--workers", "1",
                cwd=tmp_path, extra_env={"RAY_TMPDIR": str(ray_tmp)},
            )  # fmt: skip
            assert server.seen_headers  # the actors reached the server, with the key
        assert done.returncode != 0, done.stderr  # every episode failed
        assert "SECRET" not in done.stdout + done.stderr, done.stderr
        logs = [p for p in ray_tmp.rglob("*") if p.is_file() and "logs" in p.parts]
        assert logs, f"Ray wrote no logs under {ray_tmp}"
        assert leaks(ray_tmp) == []
        assert leaks(tmp_path) == []
    finally:
        shutil.rmtree(ray_tmp, ignore_errors=True)
