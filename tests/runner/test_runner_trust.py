"""Runs a researcher can trust: Ctrl-C, workers that die with the driver, agent errors,
agent options checked first, failed starts, all through the real command line."""

from __future__ import annotations

import contextlib
import importlib.util
import json
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import psutil
import pytest

from tests.runner.helpers import comparable

ROOT = Path(__file__).resolve().parents[2]

# A user's agent module: a factory with a typed option, and one whose act raises once.
PLUGIN = """
from cpartnr.agents.scripted import make_scripted


def make_typed(agent_id, k: int = 1):
    return make_scripted(agent_id)


class Boom:
    kind = "boom"

    def __init__(self, agent_id, fail_on: str = ""):
        self.agent_id = agent_id
        self.fail_on = fail_on
        self.inner = make_scripted(agent_id)

    def reset(self, view):
        self.episode = view.episode_id if hasattr(view, "episode_id") else ""
        self.inner.reset(view)

    async def act(self, observation):
        if self.fail_on and self.fail_on == self.episode:
            raise ZeroDivisionError("the agent divided by zero")
        return await self.inner.act(observation)

    def usage(self):
        return self.inner.usage()
"""


def cli(*args: str, cwd: Path | None = None, **popen: object) -> subprocess.Popen[str]:
    """``python -m cpartnr ARGS`` as a real process in its own process group."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in (str(ROOT), str(cwd or "")) if p)}
    return subprocess.Popen(
        [sys.executable, "-m", "cpartnr", *args],
        cwd=cwd or ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        **popen,  # type: ignore[call-overload]
    )


def run(*args: str, cwd: Path | None = None, timeout: float = 120) -> tuple[int, str, str]:
    proc = cli(*args, cwd=cwd)
    out, err = proc.communicate(timeout=timeout)
    return proc.returncode, out, err


def wait_for_lines(results: Path, n: int, timeout: float = 60) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if results.exists() and results.read_text().count("\n") >= n:
            return
        time.sleep(0.05)
    raise AssertionError(f"{results} never reached {n} lines")


def ctrl_c(proc: subprocess.Popen[str], *, times: int = 1, timeout: float = 30) -> str:
    """``times`` SIGINTs to the process group; it must end within 2 s of the first, with
    exit code 130 and no traceback. Returns its stderr."""
    started = time.monotonic()
    for _ in range(times):
        os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=timeout)
    took = time.monotonic() - started
    assert proc.returncode == 130, err
    assert "Traceback" not in err, err
    assert took < 2.0, took  # SIGINT to the end of the process (its stderr closed)
    return err


def children(pid: int) -> list[int]:
    """Processes whose parent is ``pid`` or that were in its process group."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()
        state, ppid, pgrp = fields[0], int(fields[1]), int(fields[2])
        if state != "Z" and (ppid == pid or pgrp == pid) and int(entry.name) != pid:
            found.append(int(entry.name))
    return found


SWEEP = ("ablate", "--limit", "1000", "--workers", "2", "--no-oracle", "--no-report")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="needs fork and /proc")
def test_first_ctrl_c_stops_a_fork_sweep_with_one_line_and_resume_equals_a_clean_run(
    tmp_path: Path, mini_split: Path
) -> None:
    out = tmp_path / "run"
    args = ("ablate", "--split", str(mini_split), "--workers", "2", "--no-oracle", "--no-report")
    proc = cli(*args, "--out", str(out))
    wait_for_lines(out / "results.jsonl", 20)
    err = ctrl_c(proc)
    assert "KeyboardInterrupt" not in err, err
    lines = [line for line in err.splitlines() if line.startswith("interrupted:")]
    assert len(lines) == 1, err
    assert "--resume" in lines[0] and str(out) in lines[0]
    assert not children(proc.pid)
    done = (out / "results.jsonl").read_text().count("\n")
    assert 0 < done < 300
    code, _, err = run(*args, "--out", str(out), "--resume")
    assert code == 0, err
    clean = tmp_path / "clean"
    code, _, err = run(*args, "--out", str(clean))
    assert code == 0, err
    assert comparable(out) == comparable(clean)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="needs fork and /proc")
def test_a_second_ctrl_c_stops_at_once(tmp_path: Path) -> None:
    out = tmp_path / "run"
    proc = cli(*SWEEP, "--out", str(out))
    wait_for_lines(out / "results.jsonl", 1)
    ctrl_c(proc, times=2)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="needs fork and /proc")
def test_workers_die_with_a_killed_driver(tmp_path: Path) -> None:
    out = tmp_path / "run"
    proc = cli(*SWEEP, "--out", str(out))
    wait_for_lines(out / "results.jsonl", 1)
    workers = children(proc.pid)
    assert len(workers) >= 2, workers
    proc.kill()  # SIGKILL to the driver alone
    proc.communicate(timeout=30)
    time.sleep(2.0)
    alive = [w for w in workers if Path(f"/proc/{w}").exists() and children(proc.pid)]
    assert not alive, alive


def test_an_agent_option_of_the_wrong_type_is_refused_before_anything_runs(
    tmp_path: Path, tiny_split: Path
) -> None:
    (tmp_path / "myagents.py").write_text(PLUGIN)
    out = tmp_path / "run"
    code, _, err = run(
        "run", "--split", str(tiny_split), "--agents", "myagents:make_typed",
        "--robot-option", "k=abc", "--out", str(out), cwd=tmp_path,
    )  # fmt: skip
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1, err
    assert "k='abc'" in err and "int" in err
    assert not out.exists()
    code, _, err = run(
        "run", "--split", str(tiny_split), "--agents", "myagents:make_typed",
        "--robot-option", "k=3", "--out", str(out), cwd=tmp_path,
    )  # fmt: skip
    assert code == 0, err


def test_an_agent_that_raises_fails_its_own_episode(tmp_path: Path, tiny_split: Path) -> None:
    (tmp_path / "myagents.py").write_text(PLUGIN)
    first = json.loads((tiny_split / "episodes.jsonl").read_text().splitlines()[0])["episode_id"]
    out = tmp_path / "run"
    args = (
        "ablate", "--split", str(tiny_split), "--agents", "myagents:Boom", "--workers", "2",
        "--robot-option", f"fail_on={first}", "--out", str(out), "--no-oracle", "--no-report",
    )  # fmt: skip
    code, _, err = run(*args, cwd=tmp_path)
    assert code == 1, err  # errors above --max-error-rate 0
    assert "Traceback" not in err
    rows = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    assert len(rows) == 6 * 5
    bad = [r for r in rows if r["status"] == "error"]
    assert {r["episode_id"] for r in bad} == {first} and len(bad) == 5
    assert bad[0]["error"] == "the episode raised ZeroDivisionError: the agent divided by zero"
    log = (out / "errors.log").read_text()
    assert log.count("Traceback (most recent call last)") == 5
    assert "raise ZeroDivisionError" in log
    code, _, err = run(*args, "--resume", "--max-error-rate", "0.2", cwd=tmp_path)
    assert code == 0, err


def test_a_failed_start_leaves_no_run_directory(tmp_path: Path, tiny_split: Path) -> None:
    # The executor fails after the run directory is made (a Ray installation that cannot
    # be imported); the directory and the parents made for it go, so a retry just works.
    (tmp_path / "ray.py").write_text('raise ImportError("a broken installation")\n')
    out = tmp_path / "deep" / "run"
    args = ("run", "--split", str(tiny_split), "--out", str(out))
    code, _, err = run(*args, "--executor", "ray", cwd=tmp_path)
    assert code == 2, err
    assert "needs ray" in err
    assert not (tmp_path / "deep").exists()
    code, _, err = run(*args, cwd=tmp_path)
    assert code == 0, err


def _tiny(*more: str, split: Path, out: Path) -> tuple[int, str, str]:
    return run("ablate", "--split", str(split), "--no-oracle", "--no-report", "--workers", "1",
               "--out", str(out), *more)  # fmt: skip


def test_a_run_grows_by_the_missing_work_only(tmp_path: Path, tiny_split: Path) -> None:
    grown, clean = tmp_path / "grown", tmp_path / "clean"
    code, _, err = run("run", "--split", str(tiny_split), "--limit", "2", "--out", str(grown))
    assert code == 0, err
    code, out, err = run(
        "run", "--split", str(tiny_split), "--limit", "4", "--out", str(grown), "--resume"
    )
    assert code == 0, err
    assert "2 episodes run (2 already done)" in out
    code, out, err = _tiny("--limit", "4", "--resume", split=tiny_split, out=grown)
    assert code == 0, err
    assert "16 episodes run (4 already done)" in out  # the four other conditions
    code, out, err = _tiny("--resume", split=tiny_split, out=grown)
    assert code == 0, err
    assert "10 episodes run (20 already done)" in out
    code, _, err = _tiny(split=tiny_split, out=clean)
    assert code == 0, err
    assert comparable(grown) == comparable(clean)
    meta = json.loads((grown / "run.json").read_text())
    assert [r["changed"].get("config.selection.limit", "-") for r in meta["resumed"]][:2] == [4, 4]
    # What decides a result still must not change.
    code, _, err = _tiny("--resume", "--step-limit", "10", split=tiny_split, out=grown)
    assert code == 2 and "step_limit" in err, err


def test_merge_joins_runs_of_one_configuration_and_other_selections(
    tmp_path: Path, tiny_split: Path
) -> None:
    a, b, bad, merged = (tmp_path / n for n in ("a", "b", "bad", "merged"))
    assert _tiny("--limit", "2", split=tiny_split, out=a)[0] == 0
    assert run("run", "--split", str(tiny_split), "--out", str(b))[0] == 0
    code, _, err = run("merge", str(a), str(b), "--out", str(merged))
    assert code == 0, err
    rows = (merged / "results.jsonl").read_text().splitlines()
    assert len(rows) == 2 * 5 + 6 - 2  # a's 10, b's 6 of which 2 are a's too
    meta = json.loads((merged / "run.json").read_text())
    assert len(meta["config"]["conditions"]) == 5
    assert [p["selection"]["limit"] for p in meta["merged_from"]] == [2, None]
    assert _tiny("--limit", "2", "--step-limit", "10", split=tiny_split, out=bad)[0] == 0
    code, _, err = run("merge", str(a), str(bad), "--out", str(tmp_path / "m2"))
    assert code == 2 and "step_limit" in err, err


# A real OpenAI-compatible server process that answers slowly (a test stops and restarts it).
SERVER = """
import json, sys, time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

class H(BaseHTTPRequestHandler):
    def log_message(self, *a):
        pass
    def _send(self, body):
        data = json.dumps(body).encode()
        self.send_response(200)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(data)))
        self.end_headers()
        self.wfile.write(data)
    def do_GET(self):
        self._send({"object": "list", "data": [{"id": "m"}]})
    def do_POST(self):
        self.rfile.read(int(self.headers.get("Content-Length") or 0))
        time.sleep(0.1)
        message = {"role": "assistant", "content": "Thought: I wait.\\nWait[]"}
        choice = {"index": 0, "message": message, "finish_reason": "stop"}
        self._send({"choices": [choice], "usage": {"prompt_tokens": 5, "completion_tokens": 5}})

ThreadingHTTPServer.allow_reuse_address = True
ThreadingHTTPServer(("127.0.0.1", int(sys.argv[1])), H).serve_forever()
"""


def _serve(script: Path, port: int) -> subprocess.Popen[bytes]:
    proc = subprocess.Popen([sys.executable, str(script), str(port)])
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.5):
                return proc
        except OSError:
            time.sleep(0.05)
    proc.kill()
    raise AssertionError("the test server did not start")


def _slow_server(tmp_path: Path) -> tuple[Path, int, subprocess.Popen[bytes]]:
    """SERVER started on a free port: its script (to start it again), the port, the process."""
    script = tmp_path / "server.py"
    script.write_text(SERVER)
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    return script, port, _serve(script, port)


def _llm_sweep(split: Path, out: Path, port: int, *more: str) -> subprocess.Popen[str]:
    return cli(
        "run", "--agents", "llm", "--llm", f"http://127.0.0.1:{port}/v1", "--model", "m",
        "--split", str(split), "--out", str(out), "--max-planning-cycles", "4",
        "--max-in-flight", "1", "--no-llm-cache", "--llm-retries", "1", *more,
    )  # fmt: skip


def test_a_sweep_pauses_while_its_server_is_down_and_goes_on_when_it_is_back(
    tmp_path: Path, tiny_split: Path
) -> None:
    script, port, server = _slow_server(tmp_path)
    out = tmp_path / "run"
    sweep = _llm_sweep(tiny_split, out, port, "--server-wait", "60")
    try:
        wait_for_lines(out / "results.jsonl", 1)
        server.kill()
        server.wait()
        time.sleep(3.0)  # longer than every retry of the old client together
        assert sweep.poll() is None  # paused, not failed
        server = _serve(script, port)
        _, err = sweep.communicate(timeout=120)
    finally:
        server.kill()
        if sweep.poll() is None:
            sweep.kill()
    assert sweep.returncode == 0, err
    assert "progress: paused: the LLM server" in err and "is back after" in err, err
    rows = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    assert len(rows) == 6 and all(r["status"] == "ok" for r in rows), rows


def test_a_server_that_stays_down_fails_its_episodes_after_the_wait(
    tmp_path: Path, tiny_split: Path
) -> None:
    _, port, server = _slow_server(tmp_path)
    out = tmp_path / "run"
    sweep = _llm_sweep(tiny_split, out, port, "--server-wait", "2")
    try:
        wait_for_lines(out / "results.jsonl", 1)
        server.kill()
        _, err = sweep.communicate(timeout=120)
    finally:
        server.kill()
    assert sweep.returncode == 1, err
    assert "did not come back in 2 s" in err, err
    rows = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    assert len(rows) == 6 and any(r["status"] == "error" for r in rows)


def test_first_ctrl_c_stops_an_llm_sweep_with_one_line(tmp_path: Path, mini_split: Path) -> None:
    _, port, server = _slow_server(tmp_path)
    out = tmp_path / "run"
    sweep = _llm_sweep(mini_split, out, port)
    try:
        wait_for_lines(out / "results.jsonl", 1)
        err = ctrl_c(sweep)
    finally:
        server.kill()
        if sweep.poll() is None:
            sweep.kill()
    assert len([x for x in err.splitlines() if x.startswith("interrupted:")]) == 1, err


def test_ctrl_c_stops_a_grid_with_one_line(tmp_path: Path, mini_split: Path) -> None:
    root = tmp_path / "grid"
    proc = cli(
        "grid", "--split", str(mini_split), "--range", "3,7", "--workers", "2", "--no-report",
        "--out", str(root),
    )  # fmt: skip
    wait_for_lines(root / "range=3" / "results.jsonl", 5)
    err = ctrl_c(proc)
    assert "aborted" not in err, err
    assert len([x for x in err.splitlines() if x.startswith("interrupted:")]) == 1, err


RAY = ("ablate", "--executor", "ray", "--workers", "2", "--no-oracle", "--no-report")
needs_ray = pytest.mark.skipif(
    importlib.util.find_spec("ray") is None or not sys.platform.startswith("linux"),
    reason="needs ray and /proc",
)


def ray_tree(pid: int) -> list[psutil.Process]:
    """The processes below ``pid``: Ray's GCS, raylet, agents and the actors' workers."""
    tree = psutil.Process(pid).children(recursive=True)
    names = {p.name() for p in tree}
    assert "raylet" in names and "gcs_server" in names, names
    return tree


def running(procs: list[psutil.Process]) -> list[str]:
    """Those of ``procs`` still running (a zombie runs nothing)."""
    alive = []
    for proc in procs:
        with contextlib.suppress(psutil.Error):
            if proc.status() != psutil.STATUS_ZOMBIE:
                alive.append(f"{proc.pid} {proc.name()}")
    return alive


@pytest.fixture(scope="module")
def clean_mini(tmp_path_factory: pytest.TempPathFactory, mini_split: Path) -> list[str]:
    """The results of a clean (fork) run of the Ray tests' sweep."""
    out = tmp_path_factory.mktemp("clean") / "run"
    code, _, err = run(*RAY[:1], "--split", str(mini_split), *RAY[3:], "--out", str(out))
    assert code == 0, err
    return comparable(out)


@pytest.fixture(scope="module")
def lingering() -> Iterator[list[psutil.Process]]:
    """Processes a test leaves to stop by themselves, checked gone when the module ends.

    A killed driver's Ray agents stop once they see it gone (about 30 s on a loaded
    machine): the module's other tests run in that time instead of a sleep.
    """
    procs: list[psutil.Process] = []
    yield procs
    deadline = time.monotonic() + 90
    while running(procs) and time.monotonic() < deadline:
        time.sleep(0.5)
    assert not running(procs), running(procs)


def ray_sweep_under_way(
    tmp_path: Path, split: Path
) -> tuple[tuple[str, ...], Path, subprocess.Popen[str], list[psutil.Process]]:
    """A Ray sweep started, with a first line written: its args, folder, process and tree."""
    out = tmp_path / "run"
    args = (*RAY, "--split", str(split), "--out", str(out))
    proc = cli(*args)
    wait_for_lines(out / "results.jsonl", 1, timeout=180)
    return args, out, proc, ray_tree(proc.pid)


@pytest.mark.slow
@needs_ray
def test_a_killed_ray_driver_resumes_to_a_clean_run_and_leaves_no_process(
    tmp_path: Path, mini_split: Path, clean_mini: list[str], lingering: list[psutil.Process]
) -> None:
    args, out, proc, tree = ray_sweep_under_way(tmp_path, mini_split)
    proc.kill()  # SIGKILL to the driver alone: nothing of cpartnr runs after this
    proc.communicate(timeout=30)
    # The next run copes with what is left (its own new local instance).
    code, _, err = run(*args, "--resume", timeout=300)
    assert code == 0, err
    assert comparable(out) == clean_mini
    # Ray's processes stop with their driver: GCS and raylet within a second or so, the
    # raylet's agents once they see it gone (checked when the module ends: `lingering`).
    lingering.extend(tree)


@pytest.mark.slow
@needs_ray
def test_first_ctrl_c_stops_a_ray_sweep_within_2_s_and_resume_equals_a_clean_run(
    tmp_path: Path, mini_split: Path, clean_mini: list[str]
) -> None:
    args, out, proc, tree = ray_sweep_under_way(tmp_path, mini_split)
    err = ctrl_c(proc, timeout=60)
    lines = [x for x in err.splitlines() if x.startswith("interrupted:")]
    assert len(lines) == 1, err
    assert "--resume" in lines[0] and str(out) in lines[0]
    # The local instance was killed whole before the driver ended: nothing left running.
    assert not running(tree), running(tree)
    # Every line the summary counts is written.
    done = (out / "results.jsonl").read_text().count("\n")
    assert lines[0].startswith(f"interrupted: {done} of 300 episodes finished"), lines[0]
    code, _, err = run(*args, "--resume", timeout=300)
    assert code == 0, err
    assert comparable(out) == clean_mini


@pytest.mark.slow
@needs_ray
def test_a_second_ctrl_c_stops_a_ray_sweep_at_once(tmp_path: Path, mini_split: Path) -> None:
    _, _, proc, tree = ray_sweep_under_way(tmp_path, mini_split)
    ctrl_c(proc, times=2)
    time.sleep(0.5)  # SIGKILL was sent, not waited for
    assert not running(tree), running(tree)


@pytest.mark.slow
@needs_ray
def test_ctrl_c_stops_the_oracle_on_ray_within_2_s(mini_split: Path) -> None:
    # The oracle drives the executor under asyncio.run's own Ctrl-C handling.
    proc = cli(
        "oracle", str(mini_split), "--executor", "ray", "--workers", "2", "--no-cache", "--json"
    )
    assert proc.stdout is not None
    assert proc.stdout.readline().startswith("{")  # one episode solved: the actors are up
    tree = ray_tree(proc.pid)
    ctrl_c(proc, timeout=60)
    assert not running(tree), running(tree)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="needs /proc")
def test_a_local_instance_is_killed_with_its_children() -> None:
    from cpartnr.runner.ray_local import kill_processes

    # A parent (as the raylet) with a child in its own session (as a worker) and a grandchild.
    script = (
        "import subprocess, sys, time\n"
        "subprocess.Popen([sys.executable, '-c', 'import subprocess, sys, time; "
        'subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"]); '
        "time.sleep(60)'], start_new_session=True)\n"
        "print('up', flush=True)\n"
        "time.sleep(60)\n"
    )
    top = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE)
    assert top.stdout is not None and top.stdout.readline() == b"up\n"
    deadline = time.monotonic() + 10
    while len(psutil.Process(top.pid).children(recursive=True)) < 2:
        assert time.monotonic() < deadline
        time.sleep(0.02)
    tree = [psutil.Process(top.pid), *psutil.Process(top.pid).children(recursive=True)]
    try:
        assert kill_processes([top], wait_s=2.0) == []
        assert top.returncode == -signal.SIGKILL  # reaped: no zombie of ours
        assert not running(tree), running(tree)
    finally:
        for proc in tree:
            with contextlib.suppress(psutil.Error):
                proc.kill()


def test_exit_now_runs_the_exit_handlers_and_flushes_the_streams(tmp_path: Path) -> None:
    marker = tmp_path / "atexit"
    script = (
        "import atexit, pathlib, sys\n"
        "from cpartnr.runner.interrupts import exit_now\n"
        f"atexit.register(pathlib.Path({str(marker)!r}).write_text, 'ran')\n"
        "sys.stdout.write('kept')\n"  # buffered: a pipe is not a terminal
        "exit_now(130)\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", script],
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        timeout=60,
    )
    assert proc.returncode == 130, proc.stderr
    assert proc.stdout == "kept"
    assert marker.read_text() == "ran"
