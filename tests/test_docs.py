"""README.md and docs/: the headline tables match the JSON files they come from, links resolve.

Each headline table of README is rebuilt here from its JSON file (docs/results/, or
docs/compare-full/summary.json, docs/study/), row by row and formatted as README shows it;
a rerun that changes a figure fails here until README is updated.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

import benchmarks.agent_study as agent_study
from envcomplex.study import report as study_report

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = ROOT / "docs"
RESULTS = DOCS / "results"
PENDING_PAGES: set[str] = set()  # pages README may link to before they are written

CLASSIFIER_METHODS = (
    "ComplexityNet",
    "gradient boosting on features",
    "logistic regression on features",
    "object-count thresholds",
    "majority class",
)
CONDITIONS = ("day", "night", "rain")


def _json(path: Path) -> dict:
    return json.loads(path.read_text(encoding="utf-8"))


def _row(*cells: str) -> str:
    return "| " + " | ".join(cells) + " |"


def classifier_rows(results: dict) -> list[str]:
    """The 5-fold table: accuracy and macro recall in %, kappa, each mean ± std over folds."""
    summary = results["evaluation"]["summary"]
    methods = [(m, summary[m]) for m in CLASSIFIER_METHODS]
    methods.insert(
        1, ("ComplexityNet, `--seed 1`", results["evaluation_seed1"]["summary"]["ComplexityNet"])
    )
    rows = []
    for method, figures in methods:
        folds = figures["folds"]
        acc, rec = folds["accuracy"], folds["macro_recall"]
        qwk = folds["quadratic_weighted_kappa"]
        rows.append(
            _row(
                method,
                f"{100 * acc['mean']:.2f} ± {100 * acc['std']:.2f}",
                f"{100 * rec['mean']:.2f} ± {100 * rec['std']:.2f}",
                f"{qwk['mean']:.3f} ± {qwk['std']:.3f}",
            )
        )
    return rows


def detector_rows(figures: dict) -> list[str]:
    """Held-out mAP@0.5 per condition with its interval, AP per class, one pass."""
    rows = []
    for c in CONDITIONS:
        low, high = figures[f"map50_{c}_ci95"]
        rows.append(
            _row(
                c,
                f"{figures[f'map50_{c}']:.3f} [{low:.3f}, {high:.3f}]",
                f"{figures[f'ap50_{c}_car']:.3f}",
                f"{figures[f'ap50_{c}_obstacle']:.3f}",
                f"{figures[f'map50_{c}_single_pass']:.3f}",
            )
        )
    return rows


def env_overhead_rows(figures: dict) -> list[str]:
    return [
        _row(
            "policy step [ms]",
            *(f"{figures[f'{v}_step_ms']:.1f}" for v in ("base", "oracle", "yolo")),
        ),
        _row(
            "ratio to the base step",
            "1",
            f"{figures['ratio_oracle']:.2f}",
            f"{figures['ratio_yolo']:.2f}",
        ),
        _row("target", "", "<= 1.3", "<= 2.0"),
        _row(
            "ratio to highway-env's own step",
            *(
                f"{figures[f'{v}_step_ms'] / figures['highway_env_step_ms']:.2f}"
                for v in ("base", "oracle", "yolo")
            ),
        ),
        _row(
            "reset [ms]", *(f"{figures[f'{v}_reset_ms']:.0f}" for v in ("base", "oracle", "yolo"))
        ),
        _row(
            "level = rubric's (within one)",
            "",
            *(
                f"{100 * figures[f'{v}_agreement']:.1f} % ({100 * figures[f'{v}_agreement_within_1']:.1f} %)"
                for v in ("oracle", "yolo")
            ),
        ),
    ]


def heatmap_rows(figures: dict) -> list[str]:
    return [
        _row("`fast_ms` (128x72)", f"{figures['fast_ms']:.2f} ms", "<= 0.15 ms"),
        _row(
            "`speedup_vs_reference` (128x72)", f"{figures['speedup_vs_reference']:.0f}x", ">= 10x"
        ),
        _row("`fast_ms_full` (1280x720)", f"{figures['fast_ms_full']:.2f} ms", "<= 3 ms"),
        _row("`speedup_full` (1280x720)", f"{figures['speedup_full']:.0f}x", ">= 50x"),
        _row("`batch12_ms` (12 frames, 128x72)", f"{figures['batch12_ms']:.2f} ms", ""),
    ]


def _interval(s: dict, fmt: str) -> str:
    return f"{s['mean']:{fmt}} [{s['ci_low']:{fmt}}, {s['ci_high']:{fmt}}]"


def baseline_rows(summary: dict) -> list[str]:
    """The baseline variant's return, crash rate and speed with their 95 % intervals."""
    s = summary["variants"]["baseline"]
    return [
        _row(
            "baseline",
            _interval(s["return"], ".2f"),
            _interval(s["crash_rate"], ".2f"),
            _interval(s["speed"], ".2f"),
        )
    ]


def predict_speed_rows(figures: dict) -> list[str]:
    """``envcomplex.predict`` end to end on the real 1280x720 clip, with YOLOv3-tiny."""
    shares = " / ".join(
        f"{100 * figures[f'share_{k}']:.1f}" for k in ("detect", "decode", "classify")
    )
    return [
        _row(
            "seconds per video second (decode, detect, heat maps, classify)",
            f"{figures['seconds_per_video_second']:.3f}",
            "<= 0.2",
        ),
        _row(
            "the same, the frame stretched to a square 416x416 input (same rounds)",
            f"{figures['square_input_seconds_per_video_second']:.3f}",
            "",
        ),
        _row(
            "YOLOv3-tiny per keyframe (416x256)", f"{figures['detector_ms_per_frame']:.1f} ms", ""
        ),
        _row("share of the time: detect / decode / classify", f"{shares} %", ""),
    ]


FALLBACK_VARIANTS = (
    ("true dynamics (the info file)", "true_dynamics"),
    ("fallback: every channel at the training mean (default)", "fallback"),
    ("constant 50 km/h", "constant_50_kmh"),
    ("constant 90 km/h", "constant_90_kmh"),
    ("constant 120 km/h", "constant_120_kmh"),
)


def fallback_rows(figures: dict) -> list[str]:
    """The classifier on held-out simulator videos, with and without their dynamics."""
    rows = []
    for label, key in FALLBACK_VARIANTS:
        if key == "true_dynamics":
            cost = "(reference)"
        else:
            low, high = figures[f"cost_points_{key}_ci95"]
            cost = f"{figures[f'cost_points_{key}']:+.2f} [{low:+.2f}, {high:+.2f}]"
        rows.append(
            _row(
                label,
                f"{100 * figures[f'accuracy_{key}']:.2f} %",
                f"{100 * figures[f'macro_recall_{key}']:.2f} %",
                f"{figures[f'qwk_{key}']:.3f}",
                cost,
            )
        )
    return rows


OWN_FALLBACK_ROWS = (
    ("`complexity-sim`, true dynamics", "true_dynamics"),
    ("`complexity-sim`, the fallback (what a video without dynamics gets)", "fallback"),
    ("`complexity-sim`, a constant 50 km/h", "constant_50_kmh"),
    ("trained with half its videos' dynamics withheld, true dynamics", "withheld_true_dynamics"),
    ("trained with half its videos' dynamics withheld, the fallback", "withheld_fallback"),
    ("a camera-only network (no dynamics branch)", "camera_true_dynamics"),
)


def own_fallback_rows(figures: dict) -> list[str]:
    """Classifiers on held-out simulator videos with and without dynamics: accuracy and
    macro recall, and their paired costs against the shipped classifier with dynamics."""
    rows = []
    for label, key in OWN_FALLBACK_ROWS:
        cells = [f"{100 * figures[f'accuracy_{key}']:.2f} %",
                 f"{100 * figures[f'macro_recall_{key}']:.2f} %"]  # fmt: skip
        if key == "true_dynamics":
            cells += ["(reference)", "(reference)"]
        else:
            for name in ("cost_points", "cost_macro_recall_points"):
                low, high = figures[f"{name}_{key}_ci95"]
                cells.append(f"{figures[f'{name}_{key}']:+.2f} [{low:+.2f}, {high:+.2f}]")
        rows.append(_row(label, *cells))
    return rows


def prepare_speed_rows(figures: dict) -> list[str]:
    """``prepare --videos`` with the real YOLOv3-tiny against ``predict``, one run."""
    rounds = ", ".join(f"{r:.2f}" for r in figures["prepare_over_predict_rounds"])
    best = figures["workers_for_800"]
    return [
        _row(
            "prepare's work, seconds per 40 s 1280x720 video",
            f"{figures['prepare_seconds_per_video']:.2f}",
            "",
        ),  # fmt: skip
        _row(
            "predict's work on the same videos, the same rounds",
            f"{figures['predict_seconds_per_video']:.2f}",
            "",
        ),  # fmt: skip
        _row(
            f"prepare over predict (rounds: {rounds})",
            f"{figures['prepare_over_predict']:.2f}",
            "<= 1",
        ),  # fmt: skip
        _row(
            "the command, 1 worker, seconds per video",
            f"{figures['command_seconds_per_video_1_worker']:.2f}",
            "",
        ),  # fmt: skip
        _row(
            "the command, 2 workers, seconds per video",
            f"{figures['command_seconds_per_video_2_workers']:.2f}",
            "",
        ),  # fmt: skip
        _row(
            f"800 such videos ({best} worker{'s' if best > 1 else ''})",
            f"{figures['hours_for_800_videos']:.2f} h",
            "< 2.5 h",
        ),  # fmt: skip
    ]


def label_speed_rows(figures: dict) -> list[str]:
    """The labelling page: what a volunteer sees, with strips cold and warm; memory."""

    def both(key: str, unit: str = "ms") -> list[str]:
        return [f"{figures[f'{run}_{key}']:.0f} {unit}" for run in ("cold", "warm")]

    n = figures["cold_presses"]
    return [
        _row(
            "key press to the next segment's first frame, median",
            *both("shown_median_ms"),
            "<= 150 ms",
        ),  # fmt: skip
        _row("the same, p95", *both("shown_p95_ms"), "<= 300 ms"),
        _row(f"the same, slowest of {n}", *both("shown_max_ms"), ""),
        _row("answer request, median", *both("answer_median_ms"), ""),
        _row("answer request, slowest", *both("answer_max_ms"), "<= 200 ms"),
        _row(
            "segment shown to its keyframe strip on screen, median",
            *both("strip_shown_median_ms"),
            "",
        ),  # fmt: skip
        _row("server memory, idle", f"{figures['server_rss_idle_mib']:.0f} MiB", "", ""),
        _row(
            f"server memory with {figures['volunteers']} volunteers at once (peak)",
            f"{figures['server_rss_peak_with_volunteers_mib']:.0f} MiB",
            "",
            "",
        ),  # fmt: skip
    ]


REACH_INPUTS = (
    ("held-out simulator videos, oracle boxes", "sim_oracle"),
    ("the same videos through YOLOv3-tiny", "sim_yolov3_tiny"),
    ("real dashcam clips through YOLOv3-tiny", "real_yolov3_tiny"),
)


def reach_rows(figures: dict) -> list[str]:
    """How often the shipped classifier's reach flags segments, by input and by test."""
    rows = []
    for label, key in REACH_INPUTS:
        f = lambda name, key=key: figures[f"{key}.{name}"]  # noqa: E731
        rows.append(
            _row(
                label,
                str(f("segments")),
                f"{f('flagged')} ({100 * f('flagged_share'):.1f} %)",
                *(
                    str(f(f"by_{t}"))
                    for t in ("classes_never_seen", "heat_mass", "heat_peak", "feature_distance")
                ),
            )  # fmt: skip
        )
    return rows


LABEL_METHODS = {
    "scratch": "from scratch, random order",
    "init": "`--init`, random order",
    "init-uncertainty": "`--init`, uncertainty order",
}


def dial_rows(figures: dict) -> list[str]:
    """The env page's dial table: per env and asked level, the hit rate, tries and seconds
    per reset against the plain reset, or why the level cannot be asked for."""
    rows = []
    for env_id, m in figures["envs"].items():
        plain = m["plain_reset_s"]
        rows.append(_row(f"`{env_id}`", "plain reset", "", "", f"{plain * 1e3:.0f} ms", "1"))
        for level, v in m["levels"].items():
            if not v["reachable"]:
                rows.append(_row("", level, "not reachable", "", "", ""))
                continue
            rows.append(
                _row(
                    "",
                    level,
                    f"{v['hit_rate']:.0%}",
                    f"{v['tries']:.1f}",
                    f"{v['reset_s'] * 1e3:.0f} ms",
                    f"{v['ratio']:.1f}",
                )  # fmt: skip
            )
    return rows


def _minutes(seconds: float | None) -> str:
    return "–" if seconds is None else f"{seconds / 60:.1f} min"


def stress_rows(figures: dict) -> list[str]:
    """A policy level by level: per level, episodes started there (crash rate, speed,
    return, dial hits, seconds for them) and the windows of plain episodes (how many, the
    share followed by a crash)."""
    rows = []
    for name, p in figures["policies"].items():
        for level in map(str, range(5)):
            e, w = p["episode"][level], p["window"][level]
            if e is None:
                rows.append(_row(name, level, "not reachable", "", "", "", "", ""))
                continue
            crash = e["crashed"]
            rows.append(
                _row(
                    name,
                    level,
                    f"{crash['mean']:.2f} [{crash['ci_low']:.2f}, {crash['ci_high']:.2f}]",
                    f"{e['mean_speed']['mean']:.1f}",
                    f"{e['return']['mean']:.1f}",
                    f"{e['dial_hit_rate']:.0%}",
                    _minutes(p["seconds"][f"level-{level}"]),
                    f"{w['windows']}: {w['crashes']}",
                )  # fmt: skip
            )
    return rows


def stress_agent_rows(figures: dict) -> list[str]:
    """A trained policy level by level (as :func:`stress_rows`, IDM's own table left out),
    then its paired differences to the reference policy, per level: the crash rate and
    speed of episodes started there, and the crash rate after a window of the level."""

    def interval(d: dict, fmt: str) -> str:
        return f"{d['mean']:+{fmt}} [{d['ci_low']:+{fmt}}, {d['ci_high']:+{fmt}}]"

    agents = {k: p for k, p in figures["policies"].items() if k != "idm"}
    rows = stress_rows({**figures, "policies": agents})
    for name, d in figures["differences"].items():
        for level in map(str, range(5)):
            e, w = d["episode"].get(level), d["window"][level]
            started = ("not reachable", "") if e is None else (
                interval(e["crashed"], ".2f"), interval(e["mean_speed"], ".1f"))  # fmt: skip
            rows.append(_row(f"{name} - {d['to']}", level, *started, interval(w, ".2f")))
    return rows


def label_efficiency_rows(figures: dict) -> list[str]:
    """The own-classifier page's label-efficiency tables: macro recall against N for each
    method (mean [95 % interval], seeds), then the segments each needs to 90 % and 95 % of
    the all-labels score, and the labelling time."""

    def cell(p: dict) -> str:
        return f"{p['mean']:.3f} [{p['ci_low']:.3f}, {p['ci_high']:.3f}] ({p['n_seeds']})"

    curves = figures["curves"]
    sizes = sorted({p["n"] for m in LABEL_METHODS for p in curves[m]["macro_recall"]})
    rows = []
    for n in sizes:
        label = "0 (the shipped classifier)" if n == 0 else str(n)
        if n == figures["pool_segments"]:
            label = f"all ({n})"
        points = [{p["n"]: p for p in curves[m]["macro_recall"]}.get(n) for m in LABEL_METHODS]
        rows.append(_row(label, *("–" if p is None else cell(p) for p in points)))
    if "headline" not in figures:
        return rows

    def count(need: dict) -> str:
        return "not reached" if need["grid"] is None else f"{need['grid']}"

    head = figures["headline"]
    for method, name in LABEL_METHODS.items():
        cells = []
        for metric in ("macro_recall", "accuracy", "quadratic_weighted_kappa"):
            need = head[metric]["methods"][method]
            cells.append(f"{count(need['0.9'])} / {count(need['0.95'])}")
        hours = head["macro_recall"]["methods"][method]["0.9"]["labelling_hours"]
        cells.append("–" if hours is None else f"{hours:.1f} h")
        rows.append(_row(name, *cells))
    return rows


GAP_SOURCES = ("sim_oracle", "sim_yolov3_tiny", "real_yolov3_tiny")


def domain_gap_rows(figures: dict) -> list[str]:
    """Real clips against simulator videos: the statistics of ``benchmarks.domain_gap``."""

    def cells(fmt) -> list[str]:
        return [fmt(lambda stat, s=s: figures[f"{s}.{stat}"]) for s in GAP_SOURCES]

    vulnerable = "vulnerable road user"
    return [
        _row("boxes per keyframe", *cells(lambda f: f"{f('boxes_per_keyframe'):.2f}")),
        _row("keyframes with a box", *cells(lambda f: f"{100 * f('keyframes_with_boxes'):.0f} %")),
        _row(
            "boxes of pedestrians / cyclists",
            *cells(lambda f: f"{100 * f('group_share')[vulnerable]:.1f} %"),
        ),
        _row("heat-map mass per keyframe", *cells(lambda f: f"{f('heat_mass'):.0f}")),
        _row(
            "predicted levels 0 / 1 / 2 / 3 / 4",
            *cells(lambda f: " / ".join(f"{100 * v:.0f}" for v in f("level_share")) + " %"),
        ),
    ]


RISK_SCORES = ("predicted_expected", "rubric_score", "inverse_ttc", "neg_nearest_distance")


def risk_rows(figures: dict) -> list[str]:
    """ROC AUC of a crash within 2 s / 4 s for the trained agent's held-out episodes."""
    auc = figures["policies"]["baseline-dqn"]["auc"]

    def cell(a: dict) -> str:
        return f"{a['auc']:.2f} [{a['low']:.2f}, {a['high']:.2f}]"

    return [
        _row(f"{h} s", *(cell(auc[h]["overall"][score]) for score in RISK_SCORES))
        for h in ("2", "4")
    ]


def selection_sentence(study: dict) -> str:
    """README's figures of what keeping the best validated policy does to the baseline at the
    default setting (an agent_study JSON whose runs kept it)."""
    s = study["settings"][0]
    kept, last = s["variants"]["baseline"], s["selection"]["baseline"]["last"]
    return (
        f"the baseline's held-out crash rate from {_interval(last['crash_rate'], '.2f')} "
        f"(each run's last policy) to {_interval(kept['crash_rate'], '.2f')}, at "
        f"{kept['speed']['mean']:.1f} m/s instead of {last['speed']['mean']:.1f}, over "
        f"{kept['crash_rate']['n_seeds']} seeds"
    )


LEVELS = DOCS / "study" / "levels" / "summary.json"  # the level study's compare_agents summary


def _data_rows(lines: list[str]) -> list[str]:
    """The rows of the one report.md table in ``lines``, without its header and rule."""
    return [line for line in lines if line.startswith("|")][2:]


def level_complex_rows(summary: dict) -> list[str]:
    """The level study's levels 3-4 table, as compare_agents' report.md writes it."""
    return _data_rows(study_report._complex_lines(summary["complex_levels"]))


def level_rows(summary: dict) -> list[str]:
    """The level study's table of episodes started at each level."""
    return _data_rows(study_report._level_lines(summary["by_level"]))


def level_window_rows(summary: dict) -> list[str]:
    """The level study's table of the windows of each level."""
    return _data_rows(study_report._window_lines(summary["by_window_level"]))


STUDY = DOCS / "study" / "study.json"  # the study's settings, gathered by agent_study
STUDY_SPEED = DOCS / "study" / "speed-from-zero" / "study.json"  # both settings, speed-from-zero

HEADLINES = {
    "classifier": (RESULTS / "classifier_5fold.json", classifier_rows),
    "detector": (RESULTS / "sim_perception.json", detector_rows),
    "env overhead": (RESULTS / "env_overhead.json", env_overhead_rows),
    "agent study": (STUDY, agent_study.table_rows),
    "real-video speed": (RESULTS / "predict_speed.json", predict_speed_rows),
    "risk monitor": (RESULTS / "complexity_risk.json", risk_rows),
    "level study": (LEVELS, level_complex_rows),
}

# tables of the docs pages that are read from JSON files too: (page, file, rows)
PAGE_TABLES = {
    "real-video speed": (
        DOCS / "real-video.md",
        RESULTS / "predict_speed.json",
        predict_speed_rows,
    ),
    "real-video fallback": (
        DOCS / "real-video.md",
        RESULTS / "predict_fallback.json",
        fallback_rows,
    ),
    "own classifier: missing dynamics": (
        DOCS / "own-classifier.md",
        RESULTS / "predict_fallback.json",
        own_fallback_rows,
    ),
    "own classifier: reach": (
        DOCS / "own-classifier.md",
        RESULTS / "out_of_reach.json",
        reach_rows,
    ),
    "own classifier: prepare speed": (
        DOCS / "own-classifier.md",
        RESULTS / "prepare_speed.json",
        prepare_speed_rows,
    ),
    "labelling speed": (DOCS / "labelling.md", RESULTS / "label_speed.json", label_speed_rows),
    "heat map": (DOCS / "classifier.md", RESULTS / "heatmap_speed.json", heatmap_rows),
    "own classifier: labels needed": (
        DOCS / "own-classifier.md",
        RESULTS / "label_efficiency.json",
        label_efficiency_rows,
    ),
    "domain gap": (DOCS / "real-video.md", RESULTS / "domain_gap.json", domain_gap_rows),
    "complexity dial": (DOCS / "env.md", RESULTS / "dial_speed.json", dial_rows),
    "stress on IDM": (DOCS / "agents.md", RESULTS / "stress_idm.json", stress_rows),
    "stress on a study policy": (
        DOCS / "agents.md",
        RESULTS / "stress_study_baseline.json",
        stress_agent_rows,
    ),
    "agent study": (DOCS / "agents.md", STUDY, agent_study.table_rows),
    "agent study against noise": (DOCS / "agents.md", STUDY, agent_study.control_rows),
    "agent study under speed-from-zero": (DOCS / "agents.md", STUDY_SPEED, agent_study.table_rows),
    "agent study under speed-from-zero against noise": (
        DOCS / "agents.md",
        STUDY_SPEED,
        agent_study.control_rows,
    ),
    "level study, levels 3-4": (DOCS / "agents.md", LEVELS, level_complex_rows),
    "level study, started at each level": (DOCS / "agents.md", LEVELS, level_rows),
    "level study, windows of each level": (DOCS / "agents.md", LEVELS, level_window_rows),
    "full preset's baseline": (
        DOCS / "agents.md",
        DOCS / "compare-full" / "summary.json",
        baseline_rows,
    ),
}


def missing_rows(readme: str, path: Path, build) -> list[str]:
    """The rows built from ``path`` that README does not show verbatim."""
    lines = set(readme.splitlines())
    return [row for row in build(_json(path)) if row not in lines]


@pytest.mark.parametrize("area", sorted(HEADLINES))
def test_readme_headline_table_matches_its_json(area):
    path, build = HEADLINES[area]
    missing = missing_rows(README.read_text(encoding="utf-8"), path, build)
    assert not missing, f"README's {area} table differs from {path.relative_to(ROOT)}: {missing}"


@pytest.mark.parametrize("table", sorted(PAGE_TABLES))
def test_docs_page_table_matches_its_json(table):
    page, path, build = PAGE_TABLES[table]
    missing = missing_rows(page.read_text(encoding="utf-8"), path, build)
    assert not missing, f"{page.name}'s {table} table differs from {path.name}: {missing}"


def test_a_changed_figure_is_caught():
    page, path, build = PAGE_TABLES["heat map"]
    text = page.read_text(encoding="utf-8")
    row = build(_json(path))[0]
    changed = text.replace(row, row.replace(" ms |", "1 ms |", 1))
    assert missing_rows(text, path, build) == []
    assert missing_rows(changed, path, build) == [row]


def test_copied_results_equal_their_source():
    """The copies in docs/results/ are what the shipped weights' JSON files hold."""
    weights = ROOT / "envcomplex" / "weights"
    copy = _json(RESULTS / "classifier_5fold.json")
    source = _json(weights / "complexity-sim.json")
    assert copy["evaluation"] == source["evaluation"]
    assert copy["evaluation_seed1"] == source["evaluation_seed1"]


def test_agent_tables_name_the_commit_of_their_figures():
    summary = _json(DOCS / "compare-full" / "summary.json")
    assert f"`{summary['git_commit'][:7]}`" in (DOCS / "agents.md").read_text(encoding="utf-8")
    commit = _json(STUDY)["git_commit"]
    for text in (README.read_text(encoding="utf-8"), (DOCS / "agents.md").read_text("utf-8")):
        assert f"`{commit[:7]}`" in text
    commit = _json(STUDY_SPEED)["git_commit"]
    assert f"`{commit[:7]}`" in (DOCS / "agents.md").read_text(encoding="utf-8")


def _flat(text: str) -> str:
    return " ".join(text.split())


def test_readme_states_the_power_of_the_agent_study():
    sentence = agent_study.power_sentence(_json(STUDY))
    assert _flat(sentence) in _flat(README.read_text(encoding="utf-8"))


def test_readme_and_agents_state_what_keeping_the_best_policy_does():
    sentence = _flat(selection_sentence(_json(STUDY)))
    for page in (README, DOCS / "agents.md"):
        assert sentence in _flat(page.read_text(encoding="utf-8")), page.name


def _meets_target(s: dict, fastest: float) -> bool:
    """Issue 22's target for the baseline: a crash rate of at most 0.20 at a mean speed
    within 10 % of the full preset's."""
    return s["crash_rate"]["mean"] <= 0.20 + 1e-9 and s["speed"]["mean"] >= 0.9 * fastest


def test_readme_names_the_only_baseline_policies_that_meet_the_target():
    """README says which of the studies' baseline policies, kept or last, meet the target;
    a rerun that changes which do fails here."""
    full = _json(DOCS / "compare-full" / "summary.json")["variants"]["baseline"]["speed"]["mean"]
    policies = {}  # (setting, "kept" or "last") -> the baseline's figures, both studies
    for path in (STUDY, STUDY_SPEED):
        for s in _json(path)["settings"]:
            policies[s["setting"], "kept"] = s["variants"]["baseline"]
            policies[s["setting"], "last"] = s["selection"]["baseline"]["last"]
    assert len(policies) == 8  # two rewards x two settings x kept and last
    meeting = [key for key, p in policies.items() if _meets_target(p, full)]
    assert meeting == [("vehicles observed 5, reward speed-from-zero", "last")]
    last, kept = policies[meeting[0]], policies[meeting[0][0], "kept"]
    sentence = (
        f"within 10 % of the full preset's speed ({full:.1f} m/s, crashing in half the "
        "episodes), is met only under `--reward speed-from-zero` (speed paid from 0 m/s, not "
        f"from 20), by the default setting's last policies, just: "
        f"{_interval(last['crash_rate'], '.2f')} at {last['speed']['mean']:.1f} m/s (kept: "
        f"{kept['crash_rate']['mean']:.2f} at {kept['speed']['mean']:.1f};"
    )
    assert _flat(sentence) in _flat(README.read_text(encoding="utf-8"))


def test_cluster_page_shows_both_backend_overhead_pairs():
    page = (DOCS / "cluster.md").read_text(encoding="utf-8")
    for name, pair in (("backend_overhead.json", "first"), ("backend_overhead_2.json", "second")):
        d = _json(RESULTS / name)
        local, ray = f"{d['local']['wall_s']:.1f} s", f"{d['ray']['wall_s']:.1f} s"
        assert _row(f"wall time of the quick preset, {pair} pair", local, ray) in page, name
        assert _row("Ray over local", "", f"{d['ray_over_local']:.3f} (target <= 1.10)") in page
        assert d["identical_rows"] and f"`{d['git_commit'][:7]}`" in page, name


def test_readme_is_a_first_day_guide():
    text = README.read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 250
    # .ci/run installs and tests exactly as README says
    assert 'pip install -e ".[test,dev]" && python -m pytest' in text
    assert "pip install -e . && python -m benchmarks.compare_agents" in text
    assert "docs/dashcam.png" in text


def _pages() -> list[Path]:
    return [README, *sorted(DOCS.rglob("*.md"))]


@pytest.mark.parametrize("page", _pages(), ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(page):
    text = page.read_text(encoding="utf-8")
    broken = []
    for target in re.findall(r"\]\(([^)\s]+)\)", text):
        if re.match(r"[a-z]+:", target) or target.startswith("#"):
            continue
        resolved = (page.parent / target.split("#")[0]).resolve()
        name = resolved.relative_to(ROOT).as_posix() if resolved.is_relative_to(ROOT) else target
        if not resolved.exists() and name not in PENDING_PAGES:
            broken.append(target)
    assert not broken, f"{page.name} links to missing files: {broken}"


@pytest.mark.parametrize("page", _pages(), ids=lambda p: str(p.relative_to(ROOT)))
def test_pages_speak_of_the_project_only(page):
    """No development sessions or run numbers of past benchmark runs."""
    text = page.read_text(encoding="utf-8")
    found = re.findall(r"\b(?:[Ss]ession \d+|[Rr]uns? \d+(?:-\d+)?\b)", text)
    assert not found, f"{page.name}: {found}"


def test_the_level_study_is_whole_and_its_pages_name_its_commit():
    summary = _json(LEVELS)
    assert summary["runs_finished"] == summary["runs_planned"] == 15 and not summary["runs_failed"]
    for page in (README, DOCS / "agents.md"):
        assert f"`{summary['git_commit'][:7]}`" in page.read_text(encoding="utf-8"), page.name
