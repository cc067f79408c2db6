"""The index of a run: one compact row per result line, linking to the episode views.

Rows are arrays in the order of :data:`COLUMNS`, with conditions, agents and pages as
indices into lists and categories as a bit mask, so that a 5,000-line run stays small.
The oracle's lines (``agents == "oracle"``, added by ``cpartnr ablate``) are not rows:
they give each episode its oracle makespan, and the gap is sim steps minus that.
"""

from __future__ import annotations

from collections.abc import Mapping

from cpartnr.tasks.models import CATEGORIES
from cpartnr.view.source import ORACLE, RunSource

COLUMNS = (
    "episode", "condition", "agents", "categories", "success", "pc", "steps", "oracle",
    "sent", "failed", "view",
)  # fmt: skip


def index_data(source: RunSource, pages: Mapping[str, str]) -> dict[str, object]:
    """The index page's data; ``pages`` maps an episode id to the file of its view."""
    records = [r for r in source.results if r.status == "ok"]
    oracle = {r.episode_id: r.sim_steps for r in records if r.agents == ORACLE}
    conditions: list[str] = []
    agents: list[str] = []
    page_list = sorted(set(pages.values()))
    page_index = {p: i for i, p in enumerate(page_list)}

    def code(values: list[str], value: str) -> int:
        if value not in values:
            values.append(value)
        return values.index(value)

    rows = []
    for r in records:
        if r.agents == ORACLE:
            continue
        mask = sum(1 << i for i, c in enumerate(CATEGORIES) if c in r.categories)
        page = pages.get(r.episode_id)
        rows.append(
            [
                r.episode_id, code(conditions, r.condition), code(agents, r.agents), mask,
                1 if r.success else 0, round(r.percent_complete, 3), r.sim_steps,
                oracle.get(r.episode_id), r.messages.attempted, r.messages.failed,
                None if page is None else page_index[page],
            ]
        )  # fmt: skip
    return {
        "run": str(source.meta.get("run_id", source.root.name)),
        "split": str(source.config.get("split", "")),
        "columns": list(COLUMNS),
        "conditions": conditions,
        "agents": agents,
        "categories": list(CATEGORIES),
        "pages": page_list,
        "logged": len(pages),
        "rows": rows,
    }
