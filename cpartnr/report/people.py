"""The human-in-the-loop measures of runs a person played (the ``browser`` agent).

Per episode, from its result line and its event log (docs/people.md, "Measures"):

- task offloading: the robot's share of the propositions completed (``robot_share``);
- decision time: the person's wall seconds per decision (``decision`` events); for an LLM
  in the same seat, the seconds of its calls (``llm_call`` events), so both are "how long
  the seat took to decide";
- extraneous actions: the seat's actions that failed, or that moved or changed an object
  no proposition of the task names (Pick, Place, Rearrange and the state tools);
- messages the seat sent, and their lengths in characters.

:func:`study_sections` reports a study folder (one run directory per participant, each
with ``study.json``): the measures per participant and condition, the questionnaires, and
with ``--vs`` an LLM run's human on the same episodes and conditions beside the people.
:func:`people_sections` adds the measures to the report of one participant's run.
"""

from __future__ import annotations

import json
import statistics
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING, TypedDict

import pandas as pd

from cpartnr.jsontypes import as_float, as_list, as_object
from cpartnr.report.doc import DASH, Block, Para, Section, Table

if TYPE_CHECKING:
    from cpartnr.jsontypes import JSONObject, JSONValue

STUDY_FILE = "study.json"
QUESTIONNAIRES_FILE = "questionnaires.jsonl"
MANIPULATIONS = frozenset(
    {"Pick", "Place", "Rearrange", "Clean", "Fill", "Pour", "PowerOn", "PowerOff"}
)
"""Tools that move or change an object (their first argument)."""
SEAT = "agent_1"


def is_study(root: Path) -> bool:
    """Whether a folder is a study: no results of its own, participants' folders inside."""
    if (root / "results.jsonl").exists() or not root.is_dir():
        return False
    return any((d / STUDY_FILE).is_file() for d in root.iterdir() if d.is_dir())


def _lines(path: Path) -> list[JSONObject]:
    if not path.is_file():
        return []
    out: list[JSONObject] = []
    for line in path.read_text(encoding="utf-8").split("\n"):
        if line.strip():
            try:
                value = json.loads(line)
            except ValueError:
                continue
            if isinstance(value, dict):
                out.append(value)
    return out


def _named(value: JSONValue, objects: set[str]) -> set[str]:
    if isinstance(value, str):
        return {value} & objects
    if isinstance(value, dict):
        return set().union(set(), *(_named(v, objects) for v in value.values()))
    if isinstance(value, list):
        return set().union(set(), *(_named(v, objects) for v in value))
    return set()


def task_objects(root: Path) -> dict[str, set[str]]:
    """Per episode of the run's saved dataset, the objects its propositions name."""
    out: dict[str, set[str]] = {}
    for data in _lines(root / "dataset" / "episodes.jsonl"):
        objects = {str(as_object(o).get("id")) for o in as_list(data.get("objects"))}
        props = as_object(data.get("evaluation")).get("propositions", [])
        out[str(data.get("episode_id"))] = _named(props, objects)
    return out


def seat_of(root: Path) -> str:
    """The agent a person played in a run (``agent_1`` unless the robot was the browser)."""
    config = {}
    run = root / "run.json"
    if run.is_file():
        config = json.loads(run.read_text(encoding="utf-8")).get("config", {})
    agents = config.get("agents", {})
    if agents.get("robot", {}).get("kind") == "browser":
        return "agent_0"
    return SEAT


class EpisodeMeasures(TypedDict):
    """The measures of one episode for one seat (:func:`episode_measures`)."""

    decisions: int
    decision_s_median: float | None
    decision_s_mean: float | None
    decision_s_total: float
    actions: int
    extraneous: int
    messages: int
    message_chars: float | None
    robot_done: int
    completed: int


def episode_measures(
    events: Iterable[JSONObject], named: set[str] | None, seat: str = SEAT
) -> EpisodeMeasures:
    """The measures of one episode's event log for the agent in ``seat``."""
    decisions: list[float] = []
    calls: dict[int, float] = {}
    actions = extraneous = 0
    started: list[str] = []
    sent: list[str] = []
    satisfied: list[str | None] = []
    for e in events:
        kind = e.get("kind")
        if kind == "proposition_satisfied":
            actor = e.get("actor")
            satisfied.append(actor if isinstance(actor, str) else None)
        if e.get("agent", e.get("sender")) != seat:
            continue
        if kind == "decision":
            decisions.append(as_float(e["think_s"]))
        elif kind == "llm_call":
            calls[len(calls)] = as_float(e["latency_s"])
        elif kind == "action_started":
            started.append(str(e["action"]))
        elif kind == "action_ended":
            action = str(e["action"])
            if action.startswith("Done["):
                continue
            actions += 1
            tool, _, rest = action.partition("[")
            target = rest.rstrip("]").split(",")[0].strip()
            failed = not e.get("success", True)
            stray = named is not None and tool in MANIPULATIONS and target not in named
            extraneous += int(failed or stray)
        elif kind == "message_sent":
            sent.append(str(e.get("text", "")))
    times = decisions or list(calls.values())
    completed = [a for a in satisfied if a is not None]
    return {
        "decisions": len(times),
        "decision_s_median": statistics.median(times) if times else None,
        "decision_s_mean": statistics.fmean(times) if times else None,
        "decision_s_total": sum(times),
        "actions": actions,
        "extraneous": extraneous,
        "messages": len(sent),
        "message_chars": statistics.fmean(len(t) for t in sent) if sent else None,
        "robot_done": sum(1 for a in completed if a == "agent_0"),
        "completed": len(completed),
    }


def run_measures(root: Path, who: str = "", seat: str | None = None) -> pd.DataFrame:
    """One row per ``ok`` result line of a run with a saved event log."""
    seat = seat or seat_of(root)
    named = task_objects(root)
    rows: list[dict[str, object]] = []
    for r in _lines(root / "results.jsonl"):
        if r.get("status") != "ok" or r.get("agents") == "oracle":
            continue
        log = root / "episodes" / str(r["condition"]) / f"{r['episode_id']}.jsonl"
        if not log.is_file():
            continue
        m = episode_measures(_lines(log), named.get(str(r["episode_id"])), seat)
        share = r.get("robot_share")
        if share is None and m["completed"]:
            share = m["robot_done"] / m["completed"]
        rows.append(
            {
                "who": who or str(r.get("agents", "")),
                "episode_id": r["episode_id"],
                "condition": r["condition"],
                "success": bool(r.get("success")),
                "percent_complete": as_float(r.get("percent_complete", 0.0)),
                "offloading": share,
                **m,
            }
        )
    return pd.DataFrame(rows)


def _fmt(value: object, digits: int = 2) -> str:
    if value is None or (isinstance(value, float) and value != value):
        return DASH
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return str(value)


def summary(frame: pd.DataFrame, keys: list[str]) -> pd.DataFrame:
    """The measures averaged per group (per episode means; decision time per decision)."""
    if frame.empty:
        return frame
    out = []
    for key, group in frame.groupby(keys, sort=True):
        values = key if isinstance(key, tuple) else (key,)
        actions = group["actions"].sum()
        out.append(
            {
                **dict(zip(keys, values, strict=True)),
                "episodes": len(group),
                "success": group["success"].mean(),
                "offloading": pd.to_numeric(group["offloading"], errors="coerce").mean(),
                "decision_s_median": pd.to_numeric(
                    group["decision_s_median"], errors="coerce"
                ).median(),
                "decisions": group["decisions"].mean(),
                "extraneous": group["extraneous"].mean(),
                "extraneous_share": group["extraneous"].sum() / actions if actions else None,
                "messages": group["messages"].mean(),
                "message_chars": pd.to_numeric(group["message_chars"], errors="coerce").mean(),
            }
        )
    return pd.DataFrame(out)


HEADERS = [
    "episodes",
    "success",
    "task offloading",
    "decision s (median)",
    "decisions",
    "extraneous actions",
    "extraneous share",
    "messages sent",
    "message length (chars)",
]


def _rows(frame: pd.DataFrame, keys: list[str]) -> list[list[str]]:
    rows = []
    for r in frame.to_dict("records"):
        rows.append(
            [
                *(str(r[k]) for k in keys),
                str(r["episodes"]),
                _fmt(r["success"]),
                _fmt(r["offloading"]),
                _fmt(r["decision_s_median"]),
                _fmt(r["decisions"], 1),
                _fmt(r["extraneous"], 1),
                _fmt(r["extraneous_share"]),
                _fmt(r["messages"], 1),
                _fmt(r["message_chars"], 0),
            ]
        )
    return rows


NOTE = (
    "Task offloading: the robot's share of the propositions completed. Decision time: "
    "wall seconds per decision of the person (for an LLM human, of its calls); sim time "
    "stands still meanwhile. Extraneous actions: the seat's actions that failed or that "
    "moved or changed an object no proposition names. Messages: SendMessageTool calls of "
    "the seat and their mean length in characters."
)


def _save(frame: pd.DataFrame, out: Path, name: str) -> str:
    tables = out / "tables"
    tables.mkdir(parents=True, exist_ok=True)
    frame.to_csv(tables / f"{name}.csv", index=False)
    return f"tables/{name}.csv"


def people_sections(
    root: Path, df: pd.DataFrame, out: Path, vs: Path | None = None
) -> list[Section]:
    """The measures of a run a person played (nothing when no person played it)."""
    if not df["agents"].astype(str).str.contains("browser").any():
        return []
    frame = run_measures(root, who="person")
    if frame.empty:
        return []
    return [_measures_section(frame, out, vs, "person")]


def _measures_section(frame: pd.DataFrame, out: Path, vs: Path | None, who: str) -> Section:
    blocks: list[Block] = [Para(NOTE)]
    _save(frame, out, "people_episodes")
    by = summary(frame, ["condition"])
    csv = _save(by, out, "people_by_condition")
    caption = "Human-in-the-loop measures per condition (means per episode)."
    blocks.append(Table(["condition", *HEADERS], _rows(by, ["condition"]), caption, csv))
    if vs is not None:
        blocks.extend(_beside(frame, vs, out, who))
    return Section("people", "People in the loop", blocks)


def _beside(people: pd.DataFrame, vs: Path, out: Path, who: str) -> list[Block]:
    """The LLM human of another run on the same episodes and conditions, beside the people."""
    other = run_measures(vs, seat=SEAT)
    if other.empty:
        return [Para(f"{vs} has no event logs to compare with (run it with --save-events).")]
    pairs = set(zip(people["episode_id"], people["condition"], strict=True))
    other = other[[p in pairs for p in zip(other["episode_id"], other["condition"], strict=True)]]
    if other.empty:
        return [Para(f"{vs} has none of these episodes under these conditions.")]
    played = set(zip(other["episode_id"], other["condition"], strict=True))
    mine = people[
        [p in played for p in zip(people["episode_id"], people["condition"], strict=True)]
    ]
    both = pd.concat([mine.assign(who=who), other], ignore_index=True)
    table = summary(both, ["condition", "who"])
    csv = _save(table, out, "people_vs_llm")
    caption = (
        f"People beside the human of {vs.name} on the same {len(played)} episode-condition pairs."
    )
    return [Table(["condition", "who", *HEADERS], _rows(table, ["condition", "who"]), caption, csv)]


def questionnaire_table(root: Path, out: Path) -> list[Block]:
    """Mean (sd) of each Likert item per condition, and the free-text answers counted."""
    rows = []
    for folder in sorted(d for d in root.iterdir() if d.is_dir()):
        for q in _lines(folder / QUESTIONNAIRES_FILE):
            for item, value in as_object(q.get("answers")).items():
                rows.append(
                    {
                        "participant": q.get("participant", folder.name),
                        "condition": q.get("condition"),
                        "item": item,
                        "value": value,
                    }
                )
    if not rows:
        return [Para("No questionnaire answered yet.")]
    frame = pd.DataFrame(rows)
    csv = _save(frame, out, "questionnaires")
    numeric = frame[frame["value"].map(lambda v: isinstance(v, int) and not isinstance(v, bool))]
    conditions = sorted(frame["condition"].dropna().unique())
    table_rows = []
    for item in dict.fromkeys(frame["item"]):
        cells = [str(item)]
        for condition in conditions:
            sub = numeric[(numeric["item"] == item) & (numeric["condition"] == condition)]
            if sub.empty:
                texts = frame[(frame["item"] == item) & (frame["condition"] == condition)]
                said = sum(1 for v in texts["value"] if isinstance(v, str) and v.strip())
                cells.append(f"{said} written")
                continue
            values = [int(v) for v in sub["value"]]
            sd = statistics.stdev(values) if len(values) > 1 else 0.0
            cells.append(f"{statistics.fmean(values):.2f} ({sd:.2f}), n={len(values)}")
        table_rows.append(cells)
    caption = "Questionnaire: mean (sd) per Likert item and condition; free text counted."
    return [Table(["item", *conditions], table_rows, caption, csv)]


def study_sections(root: Path, out: Path, vs: Path | None = None) -> tuple[str, list[Section]]:
    """The report of a study folder: participants, measures, questionnaires."""
    frames = []
    plans = []
    for folder in sorted(d for d in root.iterdir() if (d / STUDY_FILE).is_file()):
        plan = json.loads((folder / STUDY_FILE).read_text(encoding="utf-8"))
        plans.append(plan)
        frame = run_measures(folder, who="people")
        if not frame.empty:
            frames.append(frame.assign(participant=folder.name))
    done = {str(f["participant"].iloc[0]): len(f) for f in frames}
    overview = Table(
        ["participant", "Latin square row", "order", "trials done"],
        [
            [
                str(p["participant"]),
                f"{p['row']} ({p['keyed_by']})",
                " → ".join(p["order"]),
                f"{done.get(str(p['participant']), 0)} of {len(p['trials'])}",
            ]
            for p in plans
        ],
        "Participants and their counterbalanced order.",
    )
    sections = [Section("study", f"Study {root.name}", [overview])]
    if frames:
        people = pd.concat(frames, ignore_index=True)
        section = _measures_section(people, out, vs, "people")
        per = summary(people, ["participant", "condition"])
        csv = _save(per, out, "people_by_participant")
        section.blocks.append(
            Table(
                ["participant", "condition", *HEADERS],
                _rows(per, ["participant", "condition"]),
                "Per participant and condition.",
                csv,
            )
        )
        sections.append(section)
    sections.append(Section("questionnaire", "Questionnaires", questionnaire_table(root, out)))
    return f"cpartnr study report: {root.name}", sections
