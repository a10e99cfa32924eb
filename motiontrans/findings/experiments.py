"""The ``paper-sim`` experiment set: every claim of issue 18 as rows over named DVC experiments.

Declared once, as data:

- :data:`PAPER_SIM`: the preset the set runs at. Its ``data`` part (synth) must be in the baseline
  commit's params.yaml, because the session list (sessions.yaml, which dvc.yaml expands) is built
  from the synth output outside ``dvc exp run``; its ``run`` part goes to every experiment as ``-S``.
- :data:`EXPERIMENTS`: one entry per distinct training run (its ``-S`` overrides, which evaluation
  scores it). Each runs once per seed of :data:`SEEDS` as ``<experiment>-s<seed>``.
- :data:`ROWS`: one line of the results table each: a claim (1-5), which experiment and which
  tasks it reads, and the paper's figure with where it is printed. An experiment may serve several
  rows (the default cotrained run is the zero-shot row, the mechanism study's "all data" row and the
  cotrained robot-task row).
- :data:`COMPARISONS`: the orderings each claim makes, checked against the error bars.

The override keys are the existing params (docs/experiments.md, "Ablations as DVC experiments");
two were added for this set: ``loader.exclude_robot_tasks`` (zero-shot training without the
few-shot robot demos of the human tasks) and ``synth.robot_demos`` (recording those demos).
"""

from __future__ import annotations

import itertools
import shlex
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

from motiontrans.errors import ConfigError
from motiontrans.registry import Registry

Side = Literal["human", "robot"]
Metric = Literal["sr", "score"]

# The embedded default's tasks (params.yaml synth.tasks): the mechanism-study set plus two
# non-pick-place tasks per side.
HUMAN_TASKS = ("bread_bucket", "banana_plate", "toy_bear_box", "press_stapler", "close_laptop")
ROBOT_TASKS = ("bread_pad", "bread_platform", "mango_bowl", "capybara_ppad", "press_mouse", "push_cube")
SEEDS = (0, 1, 2)  # training seeds (train.seed and finetune.seed)


@dataclass(frozen=True)
class Evaluation:
    """Which policy an experiment is scored on: the DVC stage that evaluates it (the experiment's
    ``dvc exp run`` target, so nothing else runs) and the metrics file it writes."""

    stage: str
    metrics: str


EVALUATIONS: Registry[Evaluation] = Registry("findings evaluation")
EVALUATIONS.add("default", Evaluation("evaluate", "data/evaluate/default/metrics.json"))
# The finetuned policy's evaluation lives outside the default target (experiments/dvc.yaml).
EVALUATIONS.add(
    "finetuned",
    Evaluation("experiments/dvc.yaml:evaluate_finetuned", "data/evaluate/finetuned/metrics.json"),
)

Override = tuple[str, Any]  # ("section.key", value): one ``-S section.key=value``


@dataclass(frozen=True)
class Preset:
    """Params the whole set runs at. ``data``: must already hold in the baseline's params.yaml;
    ``run``: applied to every experiment with ``-S``."""

    name: str
    data: tuple[Override, ...]
    run: tuple[Override, ...]
    description: str


# Few-shot demos: robot episodes of every human task; finetuning takes the first 5 or 20.
FEW_SHOT_DEMOS = 20

PAPER_SIM = Preset(
    name="paper-sim",
    data=(
        ("synth.tasks", list(HUMAN_TASKS + ROBOT_TASKS)),
        ("synth.episodes", 20),
        ("synth.width", 320),  # the prepared 224x224 crop is upscaled; the policy sees 64x64
        ("synth.height", 180),
        ("synth.robot_demos", {task: FEW_SHOT_DEMOS for task in HUMAN_TASKS}),
    ),
    run=(
        ("loader.exclude_robot_tasks", list(HUMAN_TASKS)),  # zero-shot: no robot data of human tasks
        ("loader.stats_source", "selection"),  # normalise over what is trained on (paper: unified)
        ("train.steps", 1000),
        ("train.batch_size", 16),
        ("train.warmup_steps", 50),
        ("train.checkpoint_every", 500),
        ("finetune.steps", 300),
        ("finetune.batch_size", 16),
        ("finetune.warmup_steps", 30),
        ("finetune.checkpoint_every", 300),
        ("evaluate.arrangements", 10),  # paper: 10 rollouts a task, a new arrangement each
        ("evaluate.width", 320),  # the frame the data was recorded at (the crop scales with it)
        ("evaluate.height", 180),
        ("evaluate.workers", 1),  # one process per run: `dvc queue start -j 2` runs two runs at once
        ("evaluate.record", False),  # no MCAP per rollout: the table reads metrics.json only
    ),
    description=(
        "11 tasks (5 human, 6 robot) x 20 episodes at 320x180 (calibration sessions at 1280x720), "
        "plus 20 robot demos of each human task for few-shot finetuning; the small CNN policy at "
        "64x64 input (params.yaml policy section), 1000 training steps of batch 16; finetuning 300 "
        "steps; 10 held-out arrangements per task, rendered at 320x180"
    ),
)


@dataclass(frozen=True)
class Experiment:
    """One training run (per seed): its overrides on top of the preset, and what scores it."""

    name: str
    overrides: tuple[Override, ...]
    evaluation: str = "default"  # EVALUATIONS

    def __post_init__(self) -> None:
        EVALUATIONS.get(self.evaluation)

    def run_name(self, seed: int) -> str:
        return f"{self.name}-s{seed}"


def _tasks(*names: str) -> list[str]:
    return list(names)


_PP_SET = ("mango_bowl", "capybara_ppad", "banana_plate", "toy_bear_box")


def _few_shot(name: str, shots: int, from_scratch: bool) -> Experiment:
    return Experiment(
        name,
        (
            ("finetune.tasks", list(HUMAN_TASKS)),
            ("finetune.shots", shots),
            ("finetune.from_scratch", from_scratch),
            ("evaluate.tasks", list(HUMAN_TASKS)),
        ),
        evaluation="finetuned",
    )


EXPERIMENTS: tuple[Experiment, ...] = (
    # claims 1, 3 (all data), 5: the default cotraining, every task evaluated
    Experiment("zero-shot", (("evaluate.tasks", list(HUMAN_TASKS + ROBOT_TASKS)),)),
    Experiment("human-only", (("loader.embodiments", ["human"]), ("evaluate.tasks", list(HUMAN_TASKS)))),
    # claim 2: the data-transformation ablations (paper Table design_ablation) + our no-slowdown row
    Experiment("abs-pose", (("loader.pose", "absolute"), ("evaluate.tasks", list(HUMAN_TASKS)))),
    Experiment("ed-norm", (("loader.stats_scope", "per_embodiment"), ("evaluate.tasks", list(HUMAN_TASKS)))),
    Experiment("no-slowdown", (("prepare.human_slowdown", 1.0), ("evaluate.tasks", list(HUMAN_TASKS)))),
    # claim 3: the bread_bucket mechanism study (paper Table mechanism_ablation)
    Experiment("bucket-h", (("loader.tasks", _tasks("bread_bucket")), ("evaluate.tasks", ["bread_bucket"]))),
    Experiment(
        "bucket-pad",
        (("loader.tasks", _tasks("bread_bucket", "bread_pad")), ("evaluate.tasks", ["bread_bucket"])),
    ),
    Experiment(
        "bucket-platform",
        (("loader.tasks", _tasks("bread_bucket", "bread_platform")), ("evaluate.tasks", ["bread_bucket"])),
    ),
    Experiment(
        "bucket-pad-platform",
        (
            ("loader.tasks", _tasks("bread_bucket", "bread_pad", "bread_platform")),
            ("evaluate.tasks", ["bread_bucket"]),
        ),
    ),
    Experiment(
        "bucket-pp",
        (
            ("loader.tasks", _tasks("bread_bucket", "bread_pad", "bread_platform", *_PP_SET)),
            ("evaluate.tasks", ["bread_bucket"]),
        ),
    ),
    # claim 4: few-shot finetuning from the cotrained policy vs from scratch, same demos
    _few_shot("few-shot-5", 5, False),
    _few_shot("scratch-5", 5, True),
    _few_shot("few-shot-20", 20, False),
    _few_shot("scratch-20", 20, True),
    # claim 5: robot-only training, robot tasks evaluated
    Experiment("robot-only", (("loader.embodiments", ["robot"]), ("evaluate.tasks", list(ROBOT_TASKS)))),
)


@dataclass(frozen=True)
class PaperFigure:
    """The paper's figure for a row (fractions, SR as 0..1); None where the paper prints none."""

    score: float | None
    sr: float | None
    source: str  # where it is printed


@dataclass(frozen=True)
class Row:
    """One line of the results table: mean over the selected tasks of one experiment's metrics."""

    key: str
    claim: int
    label: str
    experiment: str
    side: Side  # the tasks of this embodiment in the experiment's metrics.json
    paper: PaperFigure
    task: str | None = None  # only this task (the mechanism study reads bread_bucket)


_ABLATION = "paper Table design_ablation (mean over 13 human tasks)"
_MECHANISM = "paper Table mechanism_ablation (bread_bucket)"
_FEW_SHOT = "paper Fig. few-shot-result (plotted only; text: about +40 pts SR over from-scratch)"
_ROBOT = "paper App. Robot Tasks (mean over 15 robot tasks)"

ROWS: tuple[Row, ...] = (
    Row("zero-shot", 1, "cotrained, human tasks (MotionTrans-DP)", "zero-shot", "human",
        PaperFigure(0.492, 0.231, _ABLATION)),
    Row("human-only", 1, "human data only", "human-only", "human",
        PaperFigure(None, 0.0, "paper Sec. zero-shot Q1.3 (0% on all tasks)")),
    Row("abs-pose", 2, "w/ Abs Pose", "abs-pose", "human", PaperFigure(0.370, 0.100, _ABLATION)),
    Row("ed-norm", 2, "w/ ED-Norm", "ed-norm", "human", PaperFigure(0.341, 0.084, _ABLATION)),
    Row("no-slowdown", 2, "no slowdown (x1.0; ours)", "no-slowdown", "human",
        PaperFigure(None, None, "not in the paper")),
    Row("bucket-h", 3, "H-bucket", "bucket-h", "human", PaperFigure(0.0, 0.0, _MECHANISM), "bread_bucket"),
    Row("bucket-pad", 3, "H-bucket + R-pad", "bucket-pad", "human",
        PaperFigure(0.275, 0.0, _MECHANISM), "bread_bucket"),
    Row("bucket-platform", 3, "H-bucket + R-platform", "bucket-platform", "human",
        PaperFigure(0.5, 0.3, _MECHANISM), "bread_bucket"),
    Row("bucket-pad-platform", 3, "H-bucket + R-pad + R-platform", "bucket-pad-platform", "human",
        PaperFigure(0.625, 0.4, _MECHANISM), "bread_bucket"),
    Row("bucket-pp", 3, "H-bucket + R-pad + R-platform + PP-set", "bucket-pp", "human",
        PaperFigure(0.75, 0.7, _MECHANISM), "bread_bucket"),
    Row("bucket-all", 3, "all data", "zero-shot", "human",
        PaperFigure(0.825, 0.8, _MECHANISM), "bread_bucket"),
    Row("few-shot-5", 4, "pretrained + 5 robot demos a task", "few-shot-5", "human",
        PaperFigure(None, None, _FEW_SHOT)),
    Row("scratch-5", 4, "from scratch, 5 demos", "scratch-5", "human", PaperFigure(None, None, _FEW_SHOT)),
    Row("few-shot-20", 4, "pretrained + 20 robot demos a task", "few-shot-20", "human",
        PaperFigure(None, None, _FEW_SHOT)),
    Row("scratch-20", 4, "from scratch, 20 demos", "scratch-20", "human", PaperFigure(None, None, _FEW_SHOT)),
    Row("cotrained-robot", 5, "cotrained, robot tasks", "zero-shot", "robot",
        PaperFigure(None, 0.587, _ROBOT)),
    Row("robot-only", 5, "robot data only, robot tasks", "robot-only", "robot",
        PaperFigure(None, 0.580, _ROBOT)),
)  # fmt: skip

CLAIMS = {
    1: "Zero-shot transfer: cotrained SR on the human tasks is above 0 and above human-only training",
    2: "The data transformation matters: w/ Abs Pose and w/ ED-Norm lower Score and SR",
    3: "Mechanism study: bread_bucket Score and SR rise as robot data brackets the bucket's height",
    4: "Few-shot: pretraining beats from-scratch with the same demos, by more at 5 shots than at 20",
    5: "Robot tasks are not hurt: cotrained robot-task SR is at least robot-only SR, within noise",
}

Term = tuple[tuple[int, str], ...]  # a signed sum of rows, ((+1, "a"), (-1, "b")); () is zero


@dataclass(frozen=True)
class Comparison:
    """``higher > lower`` (kind "greater") or ``higher >= lower`` within noise ("at_least") on one
    metric; each side a signed sum of rows (a difference of rows: a gap)."""

    claim: int
    metric: Metric
    higher: Term
    lower: Term
    kind: Literal["greater", "at_least"] = "greater"


def _gt(claim: int, metric: Metric, a: str, b: str | None) -> Comparison:
    return Comparison(claim, metric, ((1, a),), ((1, b),) if b else ())


_CHAIN = ("bucket-h", "bucket-pad", "bucket-platform", "bucket-pad-platform", "bucket-pp", "bucket-all")

COMPARISONS: tuple[Comparison, ...] = (
    _gt(1, "sr", "zero-shot", None),
    _gt(1, "sr", "zero-shot", "human-only"),
    *(_gt(2, m, "zero-shot", ablation) for ablation in ("abs-pose", "ed-norm") for m in ("score", "sr")),
    *(_gt(3, "score", hi, lo) for lo, hi in itertools.pairwise(_CHAIN)),
    # the paper's SR ties H-bucket and + R-pad at 0%: SR orders the later steps only
    *(_gt(3, "sr", hi, lo) for lo, hi in itertools.pairwise(_CHAIN[1:])),
    *(
        c
        for m in ("sr", "score")
        for c in (
            _gt(4, m, "few-shot-5", "scratch-5"),
            _gt(4, m, "few-shot-20", "scratch-20"),
            Comparison(
                4, m, ((1, "few-shot-5"), (-1, "scratch-5")), ((1, "few-shot-20"), (-1, "scratch-20"))
            ),
        )
    ),
    Comparison(5, "sr", ((1, "cotrained-robot"),), ((1, "robot-only"),), kind="at_least"),
)


def experiment(name: str) -> Experiment:
    for item in EXPERIMENTS:
        if item.name == name:
            return item
    raise ConfigError(
        f"unknown findings experiment {name!r} (known: {', '.join(e.name for e in EXPERIMENTS)})"
    )


def row(key: str) -> Row:
    for item in ROWS:
        if item.key == key:
            return item
    raise ConfigError(f"unknown findings row {key!r} (known: {', '.join(r.key for r in ROWS)})")


def experiments_for_rows(keys: Sequence[str]) -> tuple[Experiment, ...]:
    """The experiments the given rows read (all of them for no keys), in :data:`EXPERIMENTS` order."""
    if not keys:
        return EXPERIMENTS
    wanted = {row(key).experiment for key in keys}
    return tuple(e for e in EXPERIMENTS if e.name in wanted)


def parse_list(text: str | None) -> list[str]:
    """A comma-separated command-line list (``--rows a,b``)."""
    return [part.strip() for part in (text or "").split(",") if part.strip()]


def parse_seeds(text: str | None) -> tuple[int, ...]:
    """``--seeds 0,1,2`` (default :data:`SEEDS`)."""
    if text is None:
        return SEEDS
    try:
        seeds = tuple(int(part) for part in parse_list(text))
    except ValueError:
        raise ConfigError(f"--seeds: expected comma-separated integers, got {text!r}") from None
    if not seeds or len(set(seeds)) != len(seeds):
        raise ConfigError(f"--seeds: give each seed once, at least one (got {text!r})")
    return seeds


# --- -S values ---------------------------------------------------------------------------------
def yaml_value(value: Any) -> str:
    """A value as DVC's ``-S key=value`` parses it (YAML flow style), deterministic."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "null"
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, str):
        return value
    if isinstance(value, Mapping):
        return (
            "{" + ", ".join(f"{k}: {yaml_value(v)}" for k, v in value.items()) + "}"
        )  # "k: v": YAML needs the space
    if isinstance(value, list | tuple):
        return "[" + ",".join(yaml_value(v) for v in value) + "]"
    raise TypeError(f"no -S form for {value!r}")


def run_overrides(exp: Experiment, seed: int, preset: Preset = PAPER_SIM) -> tuple[Override, ...]:
    """Every ``-S`` of one run: the preset's run part, the experiment's own, then the seeds; a key
    set twice keeps the last value (the experiment's over the preset's)."""
    merged: dict[str, Any] = {}
    for key, value in (*preset.run, *exp.overrides, ("train.seed", seed), ("finetune.seed", seed)):
        merged.pop(key, None)
        merged[key] = value
    return tuple(merged.items())


def queue_command(exp: Experiment, seed: int, preset: Preset = PAPER_SIM) -> list[str]:
    """``dvc exp run --queue -n <name> -S ... <target stage>`` for one run."""
    argv = ["dvc", "exp", "run", "--queue", "-n", exp.run_name(seed)]
    for key, value in run_overrides(exp, seed, preset):
        argv += ["-S", f"{key}={yaml_value(value)}"]
    argv.append(EVALUATIONS.get(exp.evaluation).stage)
    return argv


def queue_commands(
    experiments: Sequence[Experiment] = EXPERIMENTS, seeds: Sequence[int] = SEEDS, preset: Preset = PAPER_SIM
) -> list[list[str]]:
    """Every run: the trained (default-evaluation) experiments first, then the finetuned ones; each
    group seed-major, so a partial set has whole seeds. With several queue workers, every
    cotrained run then ends before a finetuning run that reuses its training (run cache) starts."""
    phases = [
        [e for e in experiments if e.evaluation == "default"],
        [e for e in experiments if e.evaluation != "default"],
    ]
    return [queue_command(exp, seed, preset) for phase in phases for seed in seeds for exp in phase]


def shell_line(argv: Sequence[str]) -> str:
    return shlex.join(argv)


def baseline_mismatches(params: Mapping[str, Any], preset: Preset = PAPER_SIM) -> list[str]:
    """The preset's data keys that the baseline params.yaml (parsed) does not hold, one line each."""
    problems = []
    for key, want in preset.data:
        section, _, name = key.partition(".")
        values = params.get(section) or {}
        if name not in values:
            problems.append(f"{key} is not set, {preset.name} needs {yaml_value(want)}")
        elif _plain(values[name]) != _plain(want):
            problems.append(f"{key} is {yaml_value(values[name])}, {preset.name} needs {yaml_value(want)}")
    return problems


def missing_keys(
    params: Mapping[str, Any], experiments: Sequence[Experiment], preset: Preset = PAPER_SIM
) -> list[str]:
    """The ``-S`` keys of these runs that the baseline params.yaml lacks: DVC applies ``-S`` as a
    Hydra override of an existing key, and refuses a key that is not there."""
    keys = dict.fromkeys(key for exp in experiments for key, _ in run_overrides(exp, SEEDS[0], preset))
    return [
        f"{key} is not in params.yaml (dvc exp run -S overrides existing keys only)"
        for key in keys
        if key.partition(".")[2] not in (params.get(key.partition(".")[0]) or {})
    ]


def _plain(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    return value


def preset_yaml(preset: Preset = PAPER_SIM) -> str:
    """The preset as params.yaml lines (``section.key: value``, data part then run part)."""
    lines = [f"# {preset.name}: {preset.description}", "# baseline params.yaml (data):"]
    lines += [f"{key}: {yaml_value(value)}" for key, value in preset.data]
    lines.append("# every experiment, with -S (run):")
    lines += [f"{key}: {yaml_value(value)}" for key, value in preset.run]
    return "\n".join(lines) + "\n"
