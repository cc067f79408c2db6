"""Table 1, Figure 3, the oracle gap, communication, paper directions and --vs on known data.

The synthetic run (tests.report.synthetic) has closed-form values: no_message succeeds
where i % 4 != 0; a mode also succeeds on the first GAINS[mode] of every 4 of those
(opaque 3, binary 2, causal and traceable 1); the oracle solves every episode but i % 10 == 9.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from cpartnr.report import comm, load_results, tables
from cpartnr.report.compare import compare_runs
from cpartnr.report.paper import agreement, directions, load_paper_table
from tests.report.synthetic import CATEGORY_CYCLE, succeeds, write_synthetic_run

N = 40


@pytest.fixture(scope="module")
def df(tmp_path_factory: pytest.TempPathFactory) -> pd.DataFrame:
    run = write_synthetic_run(
        tmp_path_factory.mktemp("run") / "syn", n_episodes=N, errors=[(3, "opaque")]
    )
    return load_results(run)


@pytest.fixture(scope="module")
def t1(df: pd.DataFrame) -> pd.DataFrame:
    return tables.table1(df, seed=0).set_index(["agents", "condition"])


def test_table1_rates_and_counts(t1: pd.DataFrame) -> None:
    base = t1.loc[("scripted", "no_message")]
    assert base["n"] == 40 and base["success_rate"] == 0.75
    assert base["completion_rate"] == pytest.approx(0.875)
    assert base["sim_steps"] == pytest.approx(1000 + 37 * 19.5)
    assert t1.loc[("scripted", "binary"), "success_rate"] == 36 / 40
    assert t1.loc[("scripted", "causal"), "success_rate"] == 33 / 40


def test_table1_errors_are_excluded_not_failures(t1: pd.DataFrame) -> None:
    opaque = t1.loc[("scripted", "opaque")]
    # Episode 3 errored: 39 rows remain, all 8 gains and 29 of the 30 base successes.
    assert (opaque["n"], opaque["n_error"]) == (39, 1)
    assert opaque["success_rate"] == 37 / 39
    assert opaque["n_pairs"] == 39


def test_table1_paired_tests_have_known_p_values(t1: pd.DataFrame) -> None:
    assert t1.loc[("scripted", "opaque"), "success_p"] == 2 / 2**8  # 8 gains, 0 losses
    assert t1.loc[("scripted", "binary"), "success_p"] == 2 / 2**6
    assert t1.loc[("scripted", "causal"), "success_p"] == 2 / 2**3
    assert t1.loc[("scripted", "binary"), "completion_p"] == 2 / 2**6  # +0.5 on 6 episodes
    # Sim steps are 50 steps more on every one of 40 episodes: the Monte Carlo floor.
    assert t1.loc[("scripted", "binary"), "sim_steps_p"] == 1 / 10_001
    assert pd.isna(t1.loc[("scripted", "no_message"), "success_p"])


def test_table1_intervals_bracket_their_rates(t1: pd.DataFrame) -> None:
    agents = t1.drop(index=[("oracle", "best plan"), ("oracle", "lower bound")])
    for prefix in ("success_rate", "completion_rate"):
        lo, est, hi = agents[f"{prefix}_low"], agents[prefix], agents[f"{prefix}_high"]
        assert ((lo <= est) & (est <= hi)).all()
    assert t1.loc[("scripted", "binary"), "success_rate_low"] < 0.9 < 1.0


def test_table1_communication_columns(t1: pd.DataFrame) -> None:
    binary = t1.loc[("scripted", "binary")]
    assert binary["comm_rate"] == 26 / 40  # i % 3 != 0
    assert binary["dialogue_length_mean"] == 1.5  # 13 episodes of 1, 13 of 2
    assert pd.isna(t1.loc[("scripted", "no_message"), "comm_rate"])


def test_table1_oracle_rows(t1: pd.DataFrame) -> None:
    oracle = t1.loc[("oracle", "best plan")]
    assert oracle["n"] == 40 and oracle["success_rate"] == 0.9
    solved = [i for i in range(N) if i % 10 != 9]
    assert oracle["sim_steps"] == pytest.approx(sum(600 + 20 * i for i in solved) / len(solved))
    assert oracle["n_solved"] == 36
    assert oracle["n_optimal"] == sum(1 for i in solved if i % 3 == 0)
    # The best plans' replays, over the episodes solved: equal to their makespans.
    assert oracle["replay_sim_steps"] == oracle["sim_steps"]
    bound = t1.loc[("oracle", "lower bound")]
    assert bound["n"] == 40 and bound["sim_steps"] == pytest.approx(100 + (N - 1) / 2)


def test_table1_is_deterministic(df: pd.DataFrame) -> None:
    pd.testing.assert_frame_equal(tables.table1(df, seed=3), tables.table1(df, seed=3))


def test_figure3_deltas_per_category(df: pd.DataFrame) -> None:
    fig3 = tables.figure3_data(df, seed=0).set_index(["condition", "category"])
    for mode in ("binary", "causal", "traceable"):
        for cat in ("constraint_free", "spatial", "temporal", "heterogeneous"):
            eps = [i for i in range(N) if cat in CATEGORY_CYCLE[i % 5]]
            gain = sum(succeeds(i, mode) - succeeds(i, "no_message") for i in eps) / len(eps)
            row = fig3.loc[(mode, cat)]
            assert row["delta"] == pytest.approx(gain)
            assert row["n_pairs"] == len(eps)
            assert row["delta_low"] <= row["delta"] <= row["delta_high"]
    assert fig3.loc[("binary", "all"), "delta"] == pytest.approx(6 / 40)
    assert fig3.loc[("opaque", "all"), "n_pairs"] == 39


def test_oracle_gap_ratios(df: pd.DataFrame) -> None:
    eps = tables.oracle_gap_episodes(df).set_index(["condition", "episode_id"])
    assert eps.loc[("binary", "syn_0002"), "ratio"] == pytest.approx((1000 + 74 + 100) / 640)
    assert pd.isna(eps.loc[("binary", "syn_0009"), "ratio"])  # the oracle did not solve it
    gap = tables.oracle_gap(tables.oracle_gap_episodes(df), seed=0).set_index("condition")
    base = gap.loc["no_message"]
    # Oracle fails 9, 19, 29, 39 (agents succeed on all four); agents fail i % 4 == 0.
    assert (base["both"], base["oracle_only"], base["agents_only"], base["neither"]) == (
        26,
        10,
        4,
        0,
    )
    assert base["oracle_success_rate"] == 0.9
    assert eps.loc[("binary", "syn_0002"), "ratio_bound"] == pytest.approx((1000 + 74 + 100) / 102)


def test_communication_counts(df: pd.DataFrame) -> None:
    by = comm.by_condition(df).set_index("condition")
    binary = by.loc["binary"]
    assert binary["attempted"] == sum(i % 3 for i in range(N))
    assert binary["failed"] == sum(1 for i in range(N) if i % 3 and i % 2)
    assert binary["failed_out_of_range"] == binary["failed"]
    assert binary["delivered"] + binary["failed"] == binary["attempted"]
    assert binary["wake_ups"] == sum(1 for i in range(N) if i % 3 and i % 6 == 0)
    assert by.loc["no_message", "attempted"] == 0
    dist = comm.dialogue_distribution(df).set_index("condition")
    assert (dist.loc["binary", "0"], dist.loc["binary", "1"], dist.loc["binary", "2"]) == (
        14,
        13,
        13,
    )
    cats = comm.by_category(df)
    assert set(cats["category"]) == {"constraint_free", "spatial", "temporal", "heterogeneous"}


def test_paper_table_and_directions(t1: pd.DataFrame) -> None:
    paper = load_paper_table()
    assert len(paper) == 10 and set(paper["model"]) == {"Llama3.1-70B", "Llama3.3-70B"}
    run = pd.DataFrame(
        {
            "agents": ["a"] * 3,
            "condition": ["no_message", "opaque", "causal"],
            "success_rate": [0.70, 0.80, 0.60],
        }
    )
    dirs = directions(run, paper)
    llama33 = dirs[dirs["model"] == "Llama3.3-70B"].set_index(["base", "other"])
    # Paper 3.3: opaque 0.786 > no_message 0.766 (same as +0.10 here); causal 0.785 > 0.766
    # (opposite of -0.10 here); causal 0.785 < opaque 0.786 (same as -0.20 here).
    assert llama33.loc[("no_message", "opaque"), "direction"] == "same"
    assert llama33.loc[("no_message", "causal"), "direction"] == "opposite"
    assert llama33.loc[("opaque", "causal"), "direction"] == "same"
    assert llama33.loc[("no_message", "opaque"), "paper_delta"] == pytest.approx(0.020)
    counts = agreement(dirs).set_index("model").loc["Llama3.3-70B"]
    assert (counts["same"], counts["opposite"], counts["tie"]) == (2, 1, 0)


def test_paper_table_with_a_missing_column_is_an_input_error(tmp_path: Path) -> None:
    from cpartnr.errors import InputFileError

    bad = tmp_path / "t.csv"
    bad.write_text("model,condition\nx,opaque\n")
    with pytest.raises(InputFileError, match="sim_steps: column missing"):
        load_paper_table(bad)


def test_a_run_against_itself_shows_no_difference(df: pd.DataFrame) -> None:
    cmp = compare_runs(df, df, seed=0).set_index(["agents", "condition"])
    assert (cmp["success_a"] == cmp["success_b"]).all()
    assert (cmp[["success_p", "completion_p", "sim_steps_p"]] == 1.0).all().all()
    assert ("oracle", "oracle") in cmp.index
    assert cmp.loc[("scripted", "opaque"), "n_pairs"] == 39


@pytest.mark.parametrize(("steps", "scale"), [([300, 900], "log"), ([0, 0], "linear")])
def test_the_oracle_gap_axis_is_log_only_when_every_ratio_is_positive(
    steps: list[int], scale: str, recwarn: pytest.WarningsRecorder
) -> None:
    from cpartnr.report import figures

    episodes = pd.DataFrame(
        {
            "agents": ["llm:x", "llm:x"],
            "condition": ["no_message", "opaque"],
            "ratio": [s / 300 for s in steps],
        }
    )
    fig = figures.oracle_gap_chart(episodes)
    assert fig.axes[0].get_yscale() == scale
    assert not [w for w in recwarn if "log-scaled" in str(w.message)]
