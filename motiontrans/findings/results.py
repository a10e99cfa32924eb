"""The results table of the ``paper-sim`` set, from the experiments' own metrics files.

Each run ``<experiment>-s<seed>`` contributes its evaluation's ``metrics.json`` (layout in
:mod:`motiontrans.evaluate.metrics`). A row's figure for one seed is the mean over the row's tasks
(its side, or its one task) of the per-task SR and Score, each task weighing the same; over seeds
it is mean +- SE (:mod:`motiontrans.findings.stats`). The rollouts behind a figure are the sum of
the per-task ``rollouts`` over its tasks and seeds. Every run of the set must be there: a missing
one is a :class:`MissingExperimentError` naming it.

Sources of metrics: ``dvc exp show --json`` (the experiments of a baseline), or a folder holding
``<run>/<metrics path>`` (metrics fetched from another machine, and the tests).
"""

from __future__ import annotations

import io
import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any, Literal

from motiontrans.errors import MotionTransError
from motiontrans.findings.experiments import (
    CLAIMS,
    COMPARISONS,
    EVALUATIONS,
    PAPER_SIM,
    ROWS,
    SEEDS,
    Comparison,
    Preset,
    Row,
    Term,
    experiment,
)
from motiontrans.findings.stats import Estimate, Outcome, combine, compare, estimate, fisher_greater
from motiontrans.io import write_bytes_atomic, write_json_atomic

# (run name, metrics path) -> the parsed metrics.json, or None when the run has none
MetricsSource = Callable[[str, str], Mapping[str, Any] | None]
Verdict = Literal["reproduced", "not reproduced", "inconclusive"]


class FindingsError(MotionTransError):
    """The metrics of the experiment set cannot give the table."""


class MissingExperimentError(FindingsError):
    def __init__(self, run: str, metrics: str, where: str) -> None:
        self.run, self.metrics = run, metrics
        super().__init__(f"{where}: experiment {run} has no {metrics} (not run, failed, or named otherwise)")


# --- sources -----------------------------------------------------------------------------------
def directory_source(root: Path) -> MetricsSource:
    """Metrics at ``root/<run>/<metrics path>``."""

    def read(run: str, metrics: str) -> Mapping[str, Any] | None:
        path = root / run / metrics
        if not path.is_file():
            return None
        try:
            data = json.loads(path.read_text())
        except json.JSONDecodeError as exc:
            raise FindingsError(f"{path}: not valid JSON ({exc})") from None
        return data if isinstance(data, Mapping) else None

    return read


def exp_show_metrics(document: Any) -> dict[str, dict[str, Any]]:
    """run name -> {metrics path: parsed metrics} from ``dvc exp show --json`` output (DVC 3: a
    list of states ``{rev, name, data: {metrics: {path: {data}}}, experiments: [{name, revs}]}``)."""
    found: dict[str, dict[str, Any]] = {}

    def visit(state: Mapping[str, Any], name: str | None) -> None:
        name = state.get("name") or name
        data = state.get("data") or {}
        files = {
            path: entry["data"]
            for path, entry in (data.get("metrics") or {}).items()
            if isinstance(entry, Mapping) and isinstance(entry.get("data"), Mapping)
        }
        if name and files:
            found.setdefault(name, {}).update(files)
        for group in state.get("experiments") or []:
            for rev in group.get("revs") or []:
                visit(rev, group.get("name"))

    for state in document if isinstance(document, list) else []:
        visit(state, None)
    return found


def dvc_source(repo: Path, rev: str | None = None) -> MetricsSource:
    """Metrics of the experiments of ``rev`` (default HEAD) through ``dvc exp show --json``."""
    from motiontrans.vcs import run_command

    args = ["dvc", "exp", "show", "--json", *(["--rev", rev] if rev else [])]
    found = exp_show_metrics(json.loads(run_command(args, repo).stdout or "[]"))

    def read(run: str, metrics: str) -> Mapping[str, Any] | None:
        return found.get(run, {}).get(metrics)

    return read


def save_metrics(
    source: MetricsSource, root: Path, rows: Sequence[Row] = ROWS, seeds: Sequence[int] = SEEDS
) -> list[Path]:
    """Copy the metrics the rows read into ``root/<run>/<metrics path>`` (the layout
    :func:`directory_source` reads), so a table can be rebuilt where the experiments are not; a
    missing run is a :class:`MissingExperimentError` and nothing is written."""
    wanted = {
        (run, metrics_path): metrics
        for r in rows
        for run, metrics_path, metrics in run_metrics(r, source, seeds, "findings-table --save-dir")
    }
    written = []
    for (run, metrics_path), metrics in sorted(wanted.items()):
        write_json_atomic(root / run / metrics_path, metrics)
        written.append(root / run / metrics_path)
    return written


def run_metrics(
    row: Row, source: MetricsSource, seeds: Sequence[int], where: str
) -> list[tuple[str, str, Mapping[str, Any]]]:
    """(run, metrics path, metrics) of each seed's run of the row's experiment; a missing one is a
    :class:`MissingExperimentError`."""
    exp = experiment(row.experiment)
    metrics_path = EVALUATIONS.get(exp.evaluation).metrics
    found = []
    for seed in seeds:
        run = exp.run_name(seed)
        metrics = source(run, metrics_path)
        if metrics is None:
            raise MissingExperimentError(run, metrics_path, where)
        found.append((run, metrics_path, metrics))
    return found


# --- rows --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class RowResult:
    row: Row
    sr: Estimate
    score: Estimate
    rollouts: int  # over the row's tasks and seeds
    seeds: tuple[int, ...]
    # the row's one task (the mechanism study): mean +- SE over the seeds whose rollouts released
    # the object of the per-seed mean release height (evaluate.metrics release_height_m), and the
    # releases behind it; None when no seed's metrics carry one
    release_height: Estimate | None = None
    releases: int = 0
    successes: int = 0  # successful rollouts behind the SR, over the row's tasks and seeds


def _exact_mean(values: Sequence[float]) -> float:
    return float(sum((Fraction(v) for v in values), Fraction(0)) / len(values))


def row_result(row: Row, source: MetricsSource, seeds: Sequence[int], where: str) -> RowResult:
    srs, scores, rollouts = [], [], 0
    heights: list[float] = []
    releases = successes = 0
    for run, metrics_path, metrics in run_metrics(row, source, seeds, where):
        tasks = [
            t
            for name, t in sorted((metrics.get("tasks") or {}).items())
            if t.get("embodiment") == row.side and (row.task is None or name == row.task)
        ]
        if not tasks:
            what = row.task or f"{row.side} task"
            raise FindingsError(f"{where}: {run}/{metrics_path} has no {what} (row {row.key})")
        srs.append(_exact_mean([float(t["sr"]) for t in tasks]))
        scores.append(_exact_mean([float(t["score"]) for t in tasks]))
        rollouts += sum(int(t["rollouts"]) for t in tasks)
        successes += sum(round(float(t["sr"]) * int(t["rollouts"])) for t in tasks)  # sr = k / n
        if row.task is not None and tasks[0].get("release_height_m") is not None:
            heights.append(float(tasks[0]["release_height_m"]))
            releases += int(tasks[0].get("releases", 0))
    height = estimate(heights) if heights else None
    return RowResult(
        row, estimate(srs), estimate(scores), rollouts, tuple(seeds), height, releases, successes
    )


# --- claims ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Pooled:
    """A rollout-level check beside the seed-level error bars: the successes and rollouts of both
    rows, and a one-sided Fisher exact p on them. For "greater" it tests the first row higher; for
    "at_least" the second (what would break the claim)."""

    successes: tuple[int, int]
    rollouts: tuple[int, int]
    p: float


@dataclass(frozen=True)
class ComparisonResult:
    comparison: Comparison
    higher: Estimate
    lower: Estimate
    outcome: Outcome
    pooled: Pooled | None = None  # SR of one row against one row; None otherwise


@dataclass(frozen=True)
class ClaimVerdict:
    claim: int
    verdict: Verdict
    comparisons: tuple[ComparisonResult, ...]


def _term(term: Term, results: Mapping[str, RowResult], metric: str) -> Estimate:
    return combine([(c, getattr(results[key], metric)) for c, key in term])


def _pooled(c: Comparison, results: Mapping[str, RowResult]) -> Pooled | None:
    if (
        c.metric != "sr"
        or len(c.higher) != 1
        or len(c.lower) != 1
        or c.higher[0][0] != 1
        or c.lower[0][0] != 1
    ):
        return None
    hi, lo = results[c.higher[0][1]], results[c.lower[0][1]]
    a, n1, b, n2 = hi.successes, hi.rollouts, lo.successes, lo.rollouts
    p = fisher_greater(a, n1, b, n2) if c.kind == "greater" else fisher_greater(b, n2, a, n1)
    return Pooled((a, b), (n1, n2), p)


def claim_verdicts(results: Mapping[str, RowResult]) -> list[ClaimVerdict]:
    """Per claim, over the comparisons whose rows are all in ``results`` (a ``--rows`` subset
    decides only what it can; a claim with none is left out): reproduced when every ordering holds
    beyond the error bars, not reproduced when one is reversed beyond them, inconclusive otherwise."""
    verdicts = []
    for claim in sorted(CLAIMS):
        done = []
        for c in COMPARISONS:
            if c.claim == claim and all(key in results for _, key in (*c.higher, *c.lower)):
                hi, lo = _term(c.higher, results, c.metric), _term(c.lower, results, c.metric)
                done.append(ComparisonResult(c, hi, lo, compare(hi, lo, c.kind), _pooled(c, results)))
        if not done:
            continue
        outcomes = {d.outcome for d in done}
        verdict: Verdict = (
            "not reproduced"
            if "reversed" in outcomes
            else "reproduced"
            if outcomes == {"holds"}
            else "inconclusive"
        )
        verdicts.append(ClaimVerdict(claim, verdict, tuple(done)))
    return verdicts


# --- rendering ---------------------------------------------------------------------------------
def _fmt(value: float | None, metric: str) -> str:
    if value is None:
        return "-"
    return f"{100 * value:.1f}%" if metric == "sr" else f"{value:.3f}"


def fmt_height(r: RowResult) -> str:
    """The release height in cm (mean ± SE over seeds, the releases behind it), or "-"."""
    e = r.release_height
    if e is None:
        return "-"
    se = "n/a" if e.se is None else f"{100 * e.se:.1f}"
    return f"{100 * e.mean:.1f} ± {se} ({r.releases})"


def fmt_estimate(e: Estimate, metric: str) -> str:
    se = "n/a" if e.se is None else _fmt(e.se, metric)
    return f"{_fmt(e.mean, metric)} ± {se}"


def _term_label(term: Term) -> str:
    if not term:
        return "0"
    parts = [
        ("" if i == 0 and c > 0 else " + " if c > 0 else " - " if i else "-") + key
        for i, (c, key) in enumerate(term)
    ]
    return "".join(parts) if len(term) == 1 else "(" + "".join(parts) + ")"


def comparison_line(r: ComparisonResult) -> str:
    c = r.comparison
    sign = ">" if c.kind == "greater" else ">="
    name = "SR" if c.metric == "sr" else "Score"
    higher = f"{_term_label(c.higher)} {fmt_estimate(r.higher, c.metric)}"
    lower = f"{_term_label(c.lower)} {fmt_estimate(r.lower, c.metric)}"
    pooled = ""
    if r.pooled is not None:
        (k1, k2), (n1, n2), p = r.pooled.successes, r.pooled.rollouts, r.pooled.p
        which = "" if r.comparison.kind == "greater" else " that the second is higher"
        pooled = f" (pooled rollouts {k1}/{n1} vs {k2}/{n2}, one-sided Fisher p{which} = {p:.2g})"
    return f"{name} {higher} {sign} {lower}: {r.outcome}{pooled}"


def render_markdown(
    results: Sequence[RowResult], verdicts: Sequence[ClaimVerdict], preset: Preset, title: str
) -> str:
    seeds = ", ".join(str(s) for s in results[0].seeds) if results else ""
    lines = [
        f"# {title}",
        "",
        f"Preset `{preset.name}`: {preset.description}. Training seeds {seeds} (train.seed and "
        "finetune.seed). Figures: mean ± standard error over the seeds (SE = s / sqrt(n), s the "
        "Bessel-corrected sample SD of the per-seed figures; each seed's figure is the mean over the "
        "row's tasks). Rollouts: the rollouts behind the figure, over its tasks and seeds. Release "
        "height (rows of one pick-place task): the height of the object's lowest point above the "
        "table where the hand let it go, in cm, mean ± SE over the seeds' means (the releases "
        "behind it in brackets).",
        "",
        "| claim | row | paper Score | paper SR | Score | SR | release height (cm) | seeds | rollouts |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        p = r.row.paper
        lines.append(
            f"| {r.row.claim} | {r.row.label} | {_fmt(p.score, 'score')} | {_fmt(p.sr, 'sr')} | "
            f"{fmt_estimate(r.score, 'score')} | {fmt_estimate(r.sr, 'sr')} | {fmt_height(r)} | "
            f"{len(r.seeds)} | {r.rollouts} |"
        )
    lines += [
        "",
        "Paper figures: " + "; ".join(f"{r.row.label}: {r.row.paper.source}" for r in results) + ".",
        "",
    ]
    lines += ["## Claims", ""]
    for v in verdicts:
        checks = "; ".join(comparison_line(c) for c in v.comparisons)
        lines.append(f"- **Claim {v.claim}** ({CLAIMS[v.claim]}): **{v.verdict}**. {checks}.")
    return "\n".join(lines) + "\n"


def write_plot(path: Path, results: Sequence[RowResult]) -> None:
    """``results.png``: SR and Score per row with SE error bars, the paper's figure as a marker
    (a PNG without timestamps: equal results, equal bytes)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    y = np.arange(len(results))[::-1]
    fig, axes = plt.subplots(1, 2, figsize=(10, 0.32 * len(results) + 1.4), dpi=100, sharey=True)
    for ax, metric in zip(axes, ("sr", "score"), strict=True):
        ests = [getattr(r, metric) for r in results]
        ax.barh(y, [e.mean for e in ests], xerr=[e.se or 0.0 for e in ests], height=0.6, label="ours")
        paper = [(yy, getattr(r.row.paper, metric)) for yy, r in zip(y, results, strict=True)]
        ax.plot(
            [v for _, v in paper if v is not None],
            [yy for yy, v in paper if v is not None],
            "kx",
            label="paper",
        )
        ax.set_xlim(0, 1.05)
        ax.set_title("SR" if metric == "sr" else "Score", fontsize=9)
        ax.legend(fontsize=7, loc="lower right")
    axes[0].set_yticks(y, [f"{r.row.claim}: {r.row.label}" for r in results], fontsize=7)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", metadata={"Software": None})
    plt.close(fig)
    write_bytes_atomic(path, buf.getvalue())


# The published table lives on the documentation site's findings page (docs/findings/paper-sim.md),
# between these markers; ``findings-table --page PAGE`` rewrites the block and nothing else.
PAGE_BEGIN = "<!-- findings-table: begin (motiontrans findings-table --page; do not edit) -->"
PAGE_END = "<!-- findings-table: end -->"
PAGE_HEADING_LEVEL = 2  # the page's own title is the only level-1 heading


def page_block(markdown: str, heading_level: int = PAGE_HEADING_LEVEL) -> str:
    """The table as the findings page carries it: between the markers, its headings moved down so
    that its title is a heading of ``heading_level``."""
    shift = "#" * (heading_level - 1)
    lines = [shift + line if line.startswith("#") else line for line in markdown.splitlines()]
    return "\n".join([PAGE_BEGIN, *lines, PAGE_END])


def embed_in_page(page: Path, markdown: str, heading_level: int = PAGE_HEADING_LEVEL) -> None:
    """Replace the block between the markers of ``page`` with the table (atomically)."""
    text = page.read_text()
    start, end = text.find(PAGE_BEGIN), text.find(PAGE_END)
    if start < 0 or end < start:
        raise FindingsError(f"{page}: no findings-table block (a line {PAGE_BEGIN!r}, then {PAGE_END!r})")
    updated = text[:start] + page_block(markdown, heading_level) + text[end + len(PAGE_END) :]
    write_bytes_atomic(page, updated.encode())


@dataclass(frozen=True)
class Findings:
    results: tuple[RowResult, ...]
    verdicts: tuple[ClaimVerdict, ...]
    markdown: str


def build_findings(
    source: MetricsSource,
    *,
    rows: Sequence[Row] = ROWS,
    seeds: Sequence[int] = SEEDS,
    preset: Preset = PAPER_SIM,
    where: str = "findings-table",
    title: str = "Findings in simulation",
) -> Findings:
    """The table and the claims' verdicts from the runs of ``rows`` x ``seeds``."""
    results = [row_result(r, source, seeds, where) for r in rows]
    verdicts = claim_verdicts({r.row.key: r for r in results})
    return Findings(tuple(results), tuple(verdicts), render_markdown(results, verdicts, preset, title))


def write_findings(findings: Findings, out: Path, plot: Path | None) -> None:
    write_bytes_atomic(out, findings.markdown.encode())
    if plot is not None:
        write_plot(plot, findings.results)
