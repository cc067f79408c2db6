"""A user study: each participant's sequence of screens and episodes, resumable at any point.

A participant sees: the instructions, a practice episode, then the study's episodes, each
under its condition, each followed by the questionnaire, then a thank-you page. The
conditions come in a counterbalanced order (:mod:`cpartnr.web.plan`); the plan is written
to ``<out>/<participant>/study.json`` before anything is shown, with the Latin square's
row, the order and the participant's token.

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
import contextlib
import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from cpartnr.errors import CpartnrError, InputFileError
from cpartnr.jsontypes import as_object
from cpartnr.protocol.conditions import as_condition
from cpartnr.runner.episode import AgentSpec, Task
from cpartnr.runner.lock import RunLock
from cpartnr.runner.rundir import RunDir, save_dataset
from cpartnr.runner.sweep import SweepRequest, make_executor, select_episodes
from cpartnr.sim.config import CONDITIONS, SimConfig
from cpartnr.tasks.models import Episode
from cpartnr.web.plan import ID, Plan, StudyTexts, Trial, append_line, make_plan, now, read_lines
from cpartnr.web.server import Hub, hub_at
from cpartnr.web.session import Session

if TYPE_CHECKING:
    from cpartnr.jsontypes import JSONLikeObject, JSONObject
    from cpartnr.llm.options import LLMOptions
    from cpartnr.tasks.dataset import Dataset

STUDY_FILE = "study.json"
PROGRESS_FILE = "progress.jsonl"
QUESTIONNAIRES_FILE = "questionnaires.jsonl"
DECISIONS_DIR = "decisions"
PRACTICE_DIR = "practice"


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
    llm: LLMOptions | None = None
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
        if not ID.fullmatch(pid):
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

    def __init__(
        self,
        options: StudyOptions,
        pid: str,
        hub: Hub,
        note: Callable[[str, str], None] | None = None,
    ) -> None:
        self._stack = contextlib.ExitStack()
        self._rundirs: dict[Path, RunDir] = {}
        self.note = note or (lambda pid, text: None)
        """Tells the researcher how far the participant is (``note(pid, text)``)."""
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
        plan = make_plan(
            self.pid,
            o.split,
            [as_condition(c) for c in o.conditions],
            o.episodes,
            o.practice,
            robot,
        )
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
        append_line(self.root / PROGRESS_FILE, {"step": step, "at": now()})
        self.note(self.pid, f"{step} done")

    def answered(self) -> set[int]:
        """The trials whose questionnaire is answered."""
        lines = read_lines(self.root / QUESTIONNAIRES_FILE)
        return {int(trial) for r in lines if isinstance(trial := r.get("trial"), int | float | str)}

    async def ask(self, screen: JSONLikeObject) -> JSONObject:
        """Put a screen on the participant's page and wait for their answer."""
        answer, _ = await self.hub.run(self.session.ask(screen))
        return answer

    async def run(self, episodes: dict[str, Episode], dataset: Dataset) -> None:
        """Everything the participant has still to do, in order."""
        with self._stack:
            await self._run(episodes, dataset)

    async def _run(self, episodes: dict[str, Episode], dataset: Dataset) -> None:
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
        n = len(plan.trials)
        for trial in plan.trials:
            await self.play(trial, self.root, episodes, dataset)
            if trial.index not in answered:
                self.note(self.pid, f"episode {trial.index} of {n} done ({trial.condition})")
                await self.questionnaire(trial)
                self.note(self.pid, f"questionnaire {trial.index} of {n} answered")
        await self.hub.run(
            self.session.show({"screen": "message", "title": "Thank you", "text": texts.thanks})
        )
        self.note(self.pid, "finished (thank-you page)")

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
                "at": now(),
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
        self, trial: Trial, root: Path, episodes: dict[str, Episode], dataset: Dataset
    ) -> None:
        """Play one trial into its run directory, unless it is there already."""
        from cpartnr.tasks.dataset import dataset_checksum

        request = self.request(trial, root)
        # Where it is served and the screens' labels are not what a resume must repeat.
        config = request.config()
        human = as_object(as_object(config["agents"])["human"])
        for name in ("label", "host", "port", "journal"):
            as_object(human["options"]).pop(name, None)
        chosen = [episodes[i] for i in request.episode_ids]
        rundir = self._rundirs.get(root)
        if rundir is None:  # opened once per server run, locked while the study runs
            self._stack.enter_context(RunLock(root))
            rundir = self._stack.enter_context(
                RunDir.open(
                    root,
                    config,
                    resume=(root / "run.json").exists(),
                    dataset_checksum=dataset_checksum(self.options.split),
                    command=self.options.command,
                )
            )
            self._rundirs[root] = rundir
            scenes = {e.scene_id: dataset.scene_of(e) for e in chosen}
            save_dataset(rundir.path, scenes.values(), chosen)
        task = Task(trial.episode_id, trial.condition)
        if task.key(request.label) in rundir.finished():
            return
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


async def run_study(
    options: StudyOptions,
    announce: Callable[[str, str], None] = print,
    note: Callable[[str, str], None] | None = None,
) -> list[Participant]:
    """Serve every participant until each has reached the thank-you page.

    Args:
        options: the study.
        announce: called with each participant's id and URL once they are served.
        note: called with a participant's id and how far they are, at each step.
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
    hub.farewell = (
        "Paused",
        "The study is paused. Keep this tab open, or come back later with the same link: "
        "you will continue where you stopped.",
    )
    people = [Participant(options, pid, hub, note) for pid in options.participants]
    for person in people:
        announce(person.pid, person.url)
    await asyncio.gather(*(person.run(by_id, dataset) for person in people))
    return people
