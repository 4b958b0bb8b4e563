"""Tests of envcomplex.labels.agree and merge: alpha by hand, kappa, merging, export."""

from __future__ import annotations

import math

import numpy as np
import pytest
from sklearn.metrics import cohen_kappa_score

from envcomplex.data.labels import read_labels
from envcomplex.labels.agree import (
    agreement,
    agreement_markdown,
    alpha_ordinal,
    bootstrap_alpha,
    coincidences,
    pair_confusion,
    pair_kappas,
    plot_pair_confusion,
)
from envcomplex.labels.merge import export_volunteer, merge_answers, write_merged


def test_alpha_ordinal_matches_a_hand_computed_example() -> None:
    # Units (0,0), (0,2), (2,2), (1,1): n_0 = 3, n_1 = 2, n_2 = 3, n = 8.
    # Ordinal distances: d01 = (3 + 2 - 5/2)^2 = 6.25, d12 = (2 + 3 - 5/2)^2 = 6.25,
    # d02 = (3 + 2 + 3 - 6/2)^2 = 25. Only unit (0,2) disagrees: o_02 = o_20 = 1.
    # D_o = 2 * 25 / 8 = 6.25; D_e = 2 (3*2*6.25 + 2*3*6.25 + 3*3*25) / (8*7) = 600/56.
    # alpha = 1 - 6.25 / (600 / 56) = 5/12.
    values = [[0, 0], [0, 2], [2, 2], [1, 1]]
    o = coincidences(values)
    assert o[0, 0] == 2 and o[0, 2] == o[2, 0] == 1 and o[1, 1] == 2 and o.sum() == 8
    assert alpha_ordinal(values) == pytest.approx(5 / 12)
    # with a third value in a unit, each pair counts 1 / (m - 1)
    assert coincidences([[0, 1, 1]])[1, 1] == pytest.approx(1.0)
    assert alpha_ordinal([[1, 1], [3, 3], [0, 0]]) == pytest.approx(1.0)
    assert math.isnan(alpha_ordinal([[2, 2], [2, 2]]))  # nothing to disagree about


def test_kappa_per_pair_is_scikit_learns_quadratic_kappa() -> None:
    a = {"s1": 0, "s2": 1, "s3": 2, "s4": 3, "s5": 1}
    b = {"s1": 0, "s2": 2, "s3": 2, "s4": 4, "s6": 0}
    (row,) = pair_kappas({"ann": a, "bob": b})
    shared = ["s1", "s2", "s3", "s4"]
    expected = cohen_kappa_score(
        [a[s] for s in shared], [b[s] for s in shared], labels=range(5), weights="quadratic"
    )
    assert row["segments"] == 4 and row["exact"] == 0.5
    assert row["kappa"] == pytest.approx(expected)
    matrix = pair_confusion({"ann": a, "bob": b})
    assert (matrix == matrix.T).all() and matrix.sum() == 8 and matrix[1, 2] == 1


def test_bootstrap_interval_holds_the_estimate_and_is_seeded() -> None:
    rng = np.random.default_rng(0)
    truth = rng.integers(0, 5, 60)
    values = [[int(t), int(np.clip(t + rng.integers(-1, 2), 0, 4))] for t in truth]
    low, high = bootstrap_alpha(values, 300, seed=1)
    assert low < alpha_ordinal(values) < high
    assert (low, high) == bootstrap_alpha(values, 300, seed=1)
    report = agreement({"ann": {f"s{i}": v[0] for i, v in enumerate(values)},
                        "bob": {f"s{i}": v[1] for i, v in enumerate(values)}}, 100)  # fmt: skip
    assert report["segments_multiply_labelled"] == 60
    assert report["distribution"]["Table II"]["percent"][0] == 32.84
    assert sum(report["distribution"]["ann"]["percent"]) == pytest.approx(100)
    assert "Krippendorff's alpha (ordinal)" in agreement_markdown(report)


def test_confusion_png(tmp_path) -> None:
    path = plot_pair_confusion(np.eye(5, dtype=int) * 3, tmp_path / "c.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_merge_takes_the_lower_median_and_lists_wide_disagreement(tmp_path) -> None:
    answers = {
        "ann": {"v@0": (1, 1), "v@4": (0, 1), "v@8": (4, 0)},
        "bob": {"v@0": (2, 1), "v@4": (0, 0), "v@8": (3, 0)},
        "cid": {"v@0": (3, 0), "v@8": (4, 1)},
    }
    merged, disputed = merge_answers(answers)
    assert merged == {"v@0": (2, 1), "v@4": (0, 1), "v@8": (4, 0)}
    assert disputed == [{"segment": "v@0", "levels": {"ann": 1, "bob": 2, "cid": 3}}]
    segments = [("v", 0.0, 4.0), ("v", 4.0, 8.0), ("v", 8.0, 12.0), ("v", 12.0, 16.0)]
    n, _ = write_merged(segments, answers, tmp_path / "m.csv", tmp_path / "r.csv")
    assert n == 3
    rows = read_labels(tmp_path / "m.csv", videos={"v"})
    assert [(r.start_s, r.complexity, r.driving) for r in rows] == [
        (0.0, 2, 1), (4.0, 0, 1), (8.0, 4, 0), (12.0, None, None),
    ]  # fmt: skip
    assert (tmp_path / "r.csv").read_text().splitlines() == [
        "segment,spread,reviewed,ann,bob,cid",
        "v@0,2,,1,2,3",
    ]
    # the lead's review wins, then gold, then the volunteers' median
    merged, _ = merge_answers(answers, reviews={"v@0": (4, 0)}, gold={"v@4": (3, 1), "v@0": (1, 1)})
    assert merged == {"v@0": (4, 0), "v@4": (3, 1), "v@8": (4, 0)}
    write_merged(segments, answers, tmp_path / "m.csv", tmp_path / "r.csv", {"v@0": (4, 0)})
    assert (tmp_path / "r.csv").read_text().splitlines()[1] == "v@0,2,4,1,2,3"
    export_volunteer(segments, answers["cid"], tmp_path / "cid.csv")
    rows = read_labels(tmp_path / "cid.csv", videos={"v"})
    assert [r.complexity for r in rows] == [3, None, 4, None]


def test_volunteers_against_gold_are_flagged_below_the_threshold() -> None:
    from envcomplex.labels.agree import agreement, agreement_markdown, gold_agreement

    gold = {f"v@{4 * k}": k % 5 for k in range(10)}
    ratings = {
        "good": dict(gold),
        "near": {s: min(4, g + (k % 2)) for k, (s, g) in enumerate(gold.items())},
        "random": {s: (3 * k + 1) % 5 for k, s in enumerate(gold)},
        "none": {"w@0": 2},
    }
    rows = {r["volunteer"]: r for r in gold_agreement(ratings, gold, 0.6)}
    assert rows["good"]["kappa"] == pytest.approx(1.0) and rows["good"]["exact"] == 1.0
    assert not rows["good"]["flagged"] and not rows["near"]["flagged"]
    assert rows["near"]["kappa"] > 0.8 and rows["near"]["exact"] == 0.6
    assert rows["random"]["kappa"] < 0.6 and rows["random"]["flagged"]
    assert rows["none"]["segments"] == 0 and not rows["none"]["flagged"]
    report = agreement(ratings, 20, 0, gold=gold)
    text = agreement_markdown(report)
    assert "| random | 10 |" in text and "**yes**" in text
