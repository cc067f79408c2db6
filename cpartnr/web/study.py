"""A user study: each participant's sequence of screens and episodes, resumable at any point.

A participant sees: the instructions, a practice episode, then the study's episodes, each
under its condition, each followed by the questionnaire, then a thank-you page. The
conditions come in a counterbalanced order: row ``r`` of a balanced Latin square
(:func:`latin_square`) keyed by the participant's id (:func:`latin_row`), and episode
``k`` is played under the ``k``-th condition of that order, cycling. The plan is written
to ``<out>/<participant>/study.json`` before anything is shown, with the row, the order
and the participant's token.

Everything a participant did is on disk the moment it is done, so a closed tab, a lost
connection or a restarted server resumes where they were: ``progress.jsonl`` (the
instructions and the practice, once each), ``results.jsonl`` (the episodes, a run
directory like any other: ``cpartnr view`` and ``cpartnr report`` read it),
``questionnaires.jsonl`` (one line per answered questionnaire) and ``decisions/`` (every
answered decision of an episode, replayed first when that episode is started again: see
:mod:`cpartnr.web.agent`). Several participants are served at once, each in their own
session.
"""

from __future__ import annotations

import asyncio
import hashlib
import json
import os
import re
import time
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cpartnr.errors import CpartnrError, InputFileError
from cpartnr.runner.episode import AgentSpec, Task
from cpartnr.runner.lock import RunLock
from cpartnr.runner.rundir import RunDir, save_dataset
from cpartnr.runner.sweep import SweepRequest, make_executor, select_episodes
from cpartnr.sim.config import CONDITIONS, SimConfig
from cpartnr.tasks.models import Episode
from cpartnr.web.server import Hub, hub_at
from cpartnr.web.session import Session, new_token

STUDY_FILE = "study.json"
PROGRESS_FILE = "progress.jsonl"
QUESTIONNAIRES_FILE = "questionnaires.jsonl"
DECISIONS_DIR = "decisions"
PRACTICE_DIR = "practice"
DEFAULT_TEXTS = Path(__file__).resolve().parent / "questionnaire.toml"
_ID = re.compile(r"[A-Za-z0-9][A-Za-z0-9_-]{0,63}")


# --- the researcher's texts ---------------------------------------------------------------


@dataclass(frozen=True)
class Item:
    """One question: a Likert item (``points`` from ``low`` to ``high``) or free text."""

    id: str
    text: str
    kind: str = "likert"
    points: int = 7
    low: str = ""
    high: str = ""
    required: bool = True


@dataclass(frozen=True)
class StudyTexts:
    """What the researcher writes: instructions, the questionnaire, the thank-you page."""

    instructions_title: str
    instructions: str
    practice_intro: str
    title: str
    intro: str
    items: tuple[Item, ...]
    thanks: str

    @classmethod
    def load(cls, path: Path | None = None) -> StudyTexts:
        """Read a questionnaire file (TOML; docs/people.md shows its shape).

        Raises:
            InputFileError: the file is unreadable, not TOML, or an item is malformed.
        """
        p = path or DEFAULT_TEXTS
        try:
            data = tomllib.loads(p.read_text(encoding="utf-8"))
        except OSError as exc:
            raise InputFileError(p, "", f"cannot be read ({exc.strerror})") from None
        except tomllib.TOMLDecodeError as exc:
            raise InputFileError(p, "", f"not valid TOML ({exc})") from None
        q = data.get("questionnaire", {})
        raw_items = q.get("items", [])
        if not isinstance(raw_items, list) or not raw_items:
            raise InputFileError(p, "questionnaire.items", "needs at least one item")
        items = []
        seen: set[str] = set()
        for i, raw in enumerate(raw_items):
            where = f"questionnaire.items.{i}"
            if not isinstance(raw, dict) or not isinstance(raw.get("text"), str):
                raise InputFileError(p, where, "needs a text")
            item_id = str(raw.get("id", ""))
            if not _ID.fullmatch(item_id) or item_id in seen:
                raise InputFileError(p, f"{where}.id", "must be a new name of letters and digits")
            seen.add(item_id)
            kind = raw.get("kind", "likert")
            if kind not in ("likert", "text"):
                raise InputFileError(p, f"{where}.kind", "must be 'likert' or 'text'")
            points = raw.get("points", 7)
            if not isinstance(points, int) or not 2 <= points <= 11:
                raise InputFileError(p, f"{where}.points", "must be a whole number from 2 to 11")
            items.append(
                Item(
                    item_id,
                    raw["text"],
                    kind,
                    points,
                    str(raw.get("low", "")),
                    str(raw.get("high", "")),
                    bool(raw.get("required", kind == "likert")),
                )
            )
        ins = data.get("instructions", {})
        return cls(
            instructions_title=str(ins.get("title", "Instructions")),
            instructions=str(ins.get("text", "")),
            practice_intro=str(ins.get("practice", "")),
            title=str(q.get("title", "A few questions")),
            intro=str(q.get("intro", "")),
            items=tuple(items),
            thanks=str(data.get("thanks", {}).get("text", "Thank you for taking part.")),
        )

    def screen(self) -> dict[str, Any]:
        """The questionnaire screen."""
        return {
            "screen": "questionnaire",
            "title": self.title,
            "intro": self.intro,
            "items": [item.__dict__ for item in self.items],
        }

    def check(self, answers: Any) -> dict[str, Any] | None:
        """The answers cleaned (strings capped), or None when a required one is missing."""
        if not isinstance(answers, dict):
            return None
        out: dict[str, Any] = {}
        for item in self.items:
            value = answers.get(item.id)
            if item.kind == "likert":
                fits = isinstance(value, int) and not isinstance(value, bool)
                value = (
                    value if isinstance(value, int) and fits and 1 <= value <= item.points else None
                )
            else:
                value = str(value or "")[:4000]
            if item.required and value in (None, ""):
                return None
            out[item.id] = value
        return out


# --- counterbalancing --------------------------------------------------------------------


def latin_square(n: int) -> list[list[int]]:
    """A balanced Latin square (Williams): each condition follows each other equally often.

    ``n`` rows for an even ``n``; for an odd one the ``n`` rows and their mirror images.
    """
    first = [0]
    low, high = 1, n - 1
    while len(first) < n:
        first.append(low)
        low += 1
        if len(first) < n:
            first.append(high)
            high -= 1
    rows = [[(c + r) % n for c in first] for r in range(n)]
    if n % 2 == 1:
        rows += [list(reversed(row)) for row in rows]
    return rows


def latin_row(participant: str, rows: int) -> tuple[int, str]:
    """The row of a participant and how it was chosen.

    An id that ends in a number (``P07``) takes row ``(number - 1) mod rows``, so that
    consecutive participants cover the square; any other id takes a row from its SHA-256.
    """
    match = re.search(r"(\d+)$", participant)
    if match is not None:
        number = int(match.group(1))
        return (number - 1) % rows, f"number {number}"
    digest = int(hashlib.sha256(participant.encode("utf-8")).hexdigest()[:12], 16)
    return digest % rows, "sha256 of the id"


@dataclass(frozen=True)
class Trial:
    """One episode of the study under one condition (``index`` from 1)."""

    index: int
    episode_id: str
    condition: str


@dataclass
class Plan:
    """A participant's plan, as ``study.json`` holds it."""

    participant: str
    token: str
    split: str
    conditions: list[str]
    episodes: list[str]
    row: int
    keyed_by: str
    order: list[str]
    trials: list[Trial]
    practice: Trial | None
    created_at: str = ""
    robot: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        """The JSON of ``study.json``."""
        data = dict(self.__dict__)
        data["trials"] = [t.__dict__ for t in self.trials]
        data["practice"] = None if self.practice is None else self.practice.__dict__
        data["latin_square"] = latin_square(len(self.conditions))
        return data

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> Plan:
        """Read ``study.json`` back."""
        data = dict(data)
        data.pop("latin_square", None)
        data["trials"] = [Trial(**t) for t in data["trials"]]
        data["practice"] = None if data["practice"] is None else Trial(**data["practice"])
        return cls(**data)


def make_plan(
    participant: str,
    split: str,
    conditions: Sequence[str],
    episodes: Sequence[str],
    practice: str | None,
    robot: dict[str, Any],
) -> Plan:
    """A new participant's plan: their row of the square, the trials, a new token."""
    square = latin_square(len(conditions))
    row, keyed_by = latin_row(participant, len(square))
    order = [conditions[c] for c in square[row]]
    trials = [
        Trial(k + 1, episode_id, order[k % len(order)]) for k, episode_id in enumerate(episodes)
    ]
    first = None if practice is None else Trial(0, practice, order[0])
    return Plan(
        participant=participant,
        token=new_token(),
        split=split,
        conditions=list(conditions),
        episodes=list(episodes),
        row=row,
        keyed_by=keyed_by,
        order=order,
        trials=trials,
        practice=first,
        created_at=_now(),
        robot=robot,
    )


def _now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S%z")


def append_line(path: Path, record: dict[str, Any]) -> None:
    """Append one JSON line and make it durable."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("a", encoding="utf-8") as f:
        f.write(json.dumps(record, ensure_ascii=False) + "\n")
        f.flush()
        os.fsync(f.fileno())


def read_lines(path: Path) -> list[dict[str, Any]]:
    """The JSON lines of a file (a torn last line is dropped)."""
    if not path.exists():
        return []
    out = []
    for line in path.read_text(encoding="utf-8").split("\n"):
        try:
            value = json.loads(line)
        except ValueError:
            continue
        if isinstance(value, dict):
            out.append(value)
    return out


# --- the study ---------------------------------------------------------------------------


@dataclass(frozen=True)
class StudyOptions:
    """What ``cpartnr study`` was asked to do."""

    participants: tuple[str, ...]
    split: str
    conditions: tuple[str, ...]
    episodes: tuple[str, ...]
    out: Path
    robot: AgentSpec
    sim: SimConfig = field(default_factory=SimConfig)
    llm: Any = None
    practice: str | None = None
    texts: StudyTexts = field(default_factory=StudyTexts.load)
    host: str = "127.0.0.1"
    port: int = 8765
    command: tuple[str, ...] = ()


def check_options(options: StudyOptions) -> None:
    """Refuse bad ids and conditions before anything starts (one sentence each).

    Raises:
        CpartnrError: a participant id is not a plain name, or repeated; a condition is
            unknown or repeated.
    """
    for pid in options.participants:
        if not _ID.fullmatch(pid):
            raise CpartnrError(
                f"participant id {pid!r} must be letters, digits, '-' or '_' (up to 64)"
            )
    if len(set(options.participants)) != len(options.participants):
        raise CpartnrError("a participant id is given twice")
    if not options.conditions:
        raise CpartnrError("--conditions names no condition")
    for condition in options.conditions:
        if condition not in CONDITIONS:
            raise CpartnrError(
                f"unknown condition {condition!r}; known conditions: {', '.join(CONDITIONS)}"
            )
    if len(set(options.conditions)) != len(options.conditions):
        raise CpartnrError("a condition is given twice in --conditions")
    if not options.episodes:
        raise CpartnrError("--episodes names no episode")


class Participant:
    """One participant's run: their plan, their folder, their session."""

    def __init__(self, options: StudyOptions, pid: str, hub: Hub) -> None:
        self.options = options
        self.pid = pid
        self.root = options.out / pid
        self.hub = hub
        self.plan = self._plan()
        session = Session(pid, token=self.plan.token, title=f"cpartnr study · {pid}")
        self.session = hub.add(session)

    def _plan(self) -> Plan:
        o = self.options
        path = self.root / STUDY_FILE
        robot = {"kind": o.robot.kind, "options": dict(o.robot.options)}
        if path.exists():
            try:
                plan = Plan.from_json(json.loads(path.read_text(encoding="utf-8")))
            except (ValueError, TypeError, KeyError) as exc:
                raise InputFileError(path, "", f"is not a study plan ({exc})") from None
            asked = (o.split, list(o.conditions), list(o.episodes), robot)
            if (plan.split, plan.conditions, plan.episodes, plan.robot) != asked:
                raise CpartnrError(
                    f"{path} was made with another split, conditions, episodes or robot; "
                    "resume with the same options or choose another --out"
                )
            return plan
        plan = make_plan(self.pid, o.split, o.conditions, o.episodes, o.practice, robot)
        self.root.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(plan.to_json(), indent=2) + "\n", encoding="utf-8")
        tmp.replace(path)
        return plan

    @property
    def url(self) -> str:
        """The participant's address (with their token)."""
        return self.hub.url(self.session)

    def done(self, step: str) -> bool:
        """Whether a once-only step (``instructions``, ``practice``) is done."""
        return any(r.get("step") == step for r in read_lines(self.root / PROGRESS_FILE))

    def mark(self, step: str) -> None:
        """Record a once-only step as done."""
        append_line(self.root / PROGRESS_FILE, {"step": step, "at": _now()})

    def answered(self) -> set[int]:
        """The trials whose questionnaire is answered."""
        lines = read_lines(self.root / QUESTIONNAIRES_FILE)
        return {int(r["trial"]) for r in lines if "trial" in r}

    async def ask(self, screen: dict[str, Any]) -> dict[str, Any]:
        """Put a screen on the participant's page and wait for their answer."""
        answer, _ = await self.hub.run(self.session.ask(screen))
        return answer

    async def run(self, episodes: dict[str, Episode], dataset: Any) -> None:
        """Everything the participant has still to do, in order."""
        texts = self.options.texts
        plan = self.plan
        if not self.done("instructions"):
            await self.ask(
                {
                    "screen": "instructions",
                    "title": texts.instructions_title,
                    "text": texts.instructions,
                    "label": "Welcome",
                }
            )
            self.mark("instructions")
        if plan.practice is not None and not self.done("practice"):
            if texts.practice_intro:
                await self.ask(
                    {
                        "screen": "instructions",
                        "title": "Practice",
                        "text": texts.practice_intro,
                        "label": "Practice",
                        "button": "Start the practice",
                    }
                )
            await self.play(plan.practice, self.root / PRACTICE_DIR, episodes, dataset)
            self.mark("practice")
        answered = self.answered()
        for trial in plan.trials:
            await self.play(trial, self.root, episodes, dataset)
            if trial.index not in answered:
                await self.questionnaire(trial)
        await self.hub.run(
            self.session.show({"screen": "message", "title": "Thank you", "text": texts.thanks})
        )

    async def questionnaire(self, trial: Trial) -> None:
        """Ask the questionnaire of a trial until it is complete; write its line."""
        texts = self.options.texts
        screen = texts.screen()
        screen["label"] = f"After episode {trial.index} of {len(self.plan.trials)}"
        while True:
            answer = await self.ask(screen)
            answers = texts.check(answer.get("answers"))
            if answers is not None:
                break
            screen = {**screen, "notice": "Please answer every question marked as required."}
        append_line(
            self.root / QUESTIONNAIRES_FILE,
            {
                "participant": self.pid,
                "trial": trial.index,
                "episode_id": trial.episode_id,
                "condition": trial.condition,
                "answers": answers,
                "at": _now(),
            },
        )

    def request(self, trial: Trial, root: Path) -> SweepRequest:
        """The sweep request of one trial (the person is the human, agent_1)."""
        o = self.options
        practice = trial.index == 0
        label = "Practice" if practice else f"Episode {trial.index} of {len(self.plan.trials)}"
        human = AgentSpec(
            "browser",
            {
                "host": o.host,
                "port": o.port,
                "session": self.pid,
                "journal": str(root / DECISIONS_DIR),
                "label": label,
            },
        )
        ids = (trial.episode_id,) if practice else tuple(t.episode_id for t in self.plan.trials)
        conditions = (trial.condition,) if practice else tuple(dict.fromkeys(self.plan.order))
        return SweepRequest(
            split=o.split,
            conditions=conditions,
            robot=o.robot,
            human=human,
            sim=o.sim,
            episode_ids=ids,
            save_events=True,
            workers=1,
            llm=o.llm,
        )

    async def play(
        self, trial: Trial, root: Path, episodes: dict[str, Episode], dataset: Any
    ) -> None:
        """Play one trial into its run directory, unless it is there already."""
        from cpartnr.tasks.dataset import dataset_checksum

        request = self.request(trial, root)
        # Where it is served and the screens' labels are not what a resume must repeat.
        config = request.config()
        for name in ("label", "host", "port", "journal"):
            config["agents"]["human"]["options"].pop(name, None)
        chosen = [episodes[i] for i in request.episode_ids]
        with (
            RunLock(root),
            RunDir.open(
                root,
                config,
                resume=(root / "run.json").exists(),
                dataset_checksum=dataset_checksum(self.options.split),
                command=self.options.command,
            ) as rundir,
        ):
            task = Task(trial.episode_id, trial.condition)
            if task.key(request.label) in rundir.finished():
                return
            scenes = {e.scene_id: dataset.scene_of(e) for e in chosen}
            save_dataset(rundir.path, scenes.values(), chosen)
            executor = make_executor(request, chosen, dataset, rundir.run_id, rundir.events_dir, 1)
            executor.start()
            try:
                async for finished in executor.results([task]):
                    rundir.append(finished.line)
            finally:
                executor.close()


def _practice_episode(options: StudyOptions, all_episodes: Sequence[Episode]) -> str | None:
    if options.practice is not None:
        return options.practice or None
    for episode in all_episodes:
        if episode.episode_id not in options.episodes:
            return episode.episode_id
    return None


async def run_study(options: StudyOptions, announce: Any = print) -> list[Participant]:
    """Serve every participant until each has reached the thank-you page.

    Args:
        options: the study.
        announce: called with each participant's id and URL once they are served.
    """
    from cpartnr.tasks.dataset import load_dataset

    check_options(options)
    dataset = load_dataset(options.split)
    practice = _practice_episode(options, dataset.episodes)
    wanted = [*options.episodes, *([practice] if practice else [])]
    chosen = select_episodes(dataset.episodes, episode_ids=wanted)
    by_id = {e.episode_id: e for e in chosen}
    options = StudyOptions(**{**options.__dict__, "practice": practice})
    hub = hub_at(options.host, options.port)
    people = [Participant(options, pid, hub) for pid in options.participants]
    for person in people:
        announce(person.pid, person.url)
    await asyncio.gather(*(person.run(by_id, dataset) for person in people))
    return people
