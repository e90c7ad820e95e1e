"""Iteration records: JSON and CSV round trips, summaries."""

from __future__ import annotations

import csv
import io
import math

import pytest

from ttdp.dp import IterationRecord, history_to_csv, load_history, save_history


def records():
    return [
        IterationRecord(1, math.inf, (1, 3, 1), (1, 4, 2, 1),
                        {"policy": 10, "value": 20, "advantage": 30},
                        {"policy": 0.1, "value": 0.2, "advantage": 0.3},
                        0.65, -1.5, 1e-4, math.nan, 2, 3),
        IterationRecord(2, 0.25, (1, 5, 1), (1, 6, 2, 1),
                        {"policy": 1, "value": 2, "advantage": 3},
                        {"policy": 0.0, "value": 0.1, "advantage": 0.1},
                        0.2, -1.7, 2e-4, 3e-4, 1, 1),
    ]


def test_json_round_trip_keeps_non_finite(tmp_path):
    h = records()
    save_history(h, tmp_path / "h.json")
    back = load_history(tmp_path / "h.json")
    assert back[1] == h[1]
    assert back[0].delta == math.inf and math.isnan(back[0].cross_error_a)
    assert back[0].ranks_a == (1, 4, 2, 1)


def test_csv_has_one_row_per_iteration(tmp_path):
    text = history_to_csv(records())
    rows = list(csv.DictReader(io.StringIO(text)))
    assert [int(r["iteration"]) for r in rows] == [1, 2]
    assert rows[1]["max_rank_a"] == "6" and rows[0]["evals_advantage"] == "30"
    save_history(records(), tmp_path / "h.csv")
    assert (tmp_path / "h.csv").read_text() == text


def test_bad_suffix():
    with pytest.raises(ValueError, match="json or .csv"):
        save_history(records(), "h.txt")


def test_summary_line():
    s = records()[1].summary()
    assert "delta 2.500e-01" in s and "rank A   6" in s
