"""The viewer in a real Chromium: floor-plan labels never overlap, the index sorts by episode.

One scripted episode per val house is played with event logs (``cpartnr run
--save-events``) and viewed (``cpartnr view``); every house's floor plan, the densest
included, is measured with the browser's own text boxes.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.browser import NEEDS_CHROMIUM, launch

from .conftest import invoke
from .test_view_browser import Opened

pytestmark = [pytest.mark.integration, NEEDS_CHROMIUM]


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        chromium = launch(pw)
        try:
            yield chromium
        finally:
            chromium.close()


@pytest.fixture(scope="module")
def every_house(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[str]]:
    """A run of one episode per val house (listed out of order), viewed."""
    from cpartnr.tasks.dataset import load_dataset

    dataset = load_dataset("val")
    first: dict[str, str] = {}
    for episode in dataset.episodes:
        first.setdefault(episode.scene_id, episode.episode_id)
    ids = sorted(first.values(), reverse=True)  # the results file is not in episode order
    out = tmp_path_factory.mktemp("houses") / "run"
    invoke(
        "run", "--episodes", ",".join(ids), "--save-events", "--workers", "1",
        "--condition", "causal", "--out", str(out),
    )  # fmt: skip
    invoke("view", str(out))
    return out, ids


OVERLAPS = """() => {
  const boxes = [...document.querySelectorAll("section.panel svg.plan text.furnlabel, "
      + "section.panel svg.plan text.roomname")].map(t => {
    const b = t.getBBox(); return [t.textContent, b.x, b.y, b.x + b.width, b.y + b.height];
  });
  const hits = [];
  const eps = 1e-3;
  for (let i = 0; i < boxes.length; i++) for (let j = i + 1; j < boxes.length; j++) {
    const a = boxes[i], b = boxes[j];
    if (a[1] < b[3] - eps && b[1] < a[3] - eps && a[2] < b[4] - eps && b[2] < a[4] - eps)
      hits.push(a[0] + " / " + b[0]);
  }
  return [boxes.length, hits];
}"""


def test_floor_plan_labels_do_not_overlap_in_any_val_house(
    browser: Any, every_house: tuple[Path, list[str]]
) -> None:
    run, ids = every_house
    views = sorted((run / "view").glob("val_*.html"))
    assert len(views) == len(ids)
    labels = 0
    for view in views:
        opened = Opened(browser, view)
        count, hits = opened.page.evaluate(OVERLAPS)
        assert hits == [], f"{view.name}: {hits[:5]}"
        labels += count
        opened.clean()
        opened.page.close()
    assert labels > 30 * len(ids)  # the labels are drawn (most furniture keeps its name)


def test_the_index_sorts_by_episode(browser: Any, every_house: tuple[Path, list[str]]) -> None:
    run, ids = every_house
    opened = Opened(browser, run / "view" / "index.html")
    page = opened.page
    page.select_option("#f-sort", "steps")
    page.select_option("#f-sort", "episode")
    shown = page.eval_on_selector_all(
        "table.index tbody tr", "rows => rows.map(r => r.cells[0].textContent)"
    )
    assert shown == sorted(
        ids, key=lambda i: [int(n) if n.isdigit() else n for n in re.split(r"(\d+)", i)]
    )
    assert shown != ids
    opened.clean()
    page.close()
