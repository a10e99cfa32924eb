"""The experiment set as data: rows, experiments, the queue command list, the baseline check."""

from __future__ import annotations

import yaml

from motiontrans.findings.experiments import (
    COMPARISONS,
    EXPERIMENTS,
    PAPER_SIM,
    ROWS,
    SEEDS,
    baseline_mismatches,
    experiment,
    experiments_for_rows,
    missing_keys,
    queue_command,
    queue_commands,
    yaml_value,
)


def test_every_row_reads_a_declared_experiment_and_every_comparison_declared_rows() -> None:
    keys = {r.key for r in ROWS}
    assert len(keys) == len(ROWS) and len({e.name for e in EXPERIMENTS}) == len(EXPERIMENTS)
    assert {r.experiment for r in ROWS} == {e.name for e in EXPERIMENTS}
    for c in COMPARISONS:
        assert {key for _, key in (*c.higher, *c.lower)} <= keys
    assert {r.claim for r in ROWS} == {1, 2, 3, 4, 5} and len(SEEDS) >= 3


def test_the_queue_command_of_one_run() -> None:
    argv = queue_command(experiment("bucket-pad"), 1)
    assert argv[:6] == ["dvc", "exp", "run", "--queue", "-n", "bucket-pad-s1"]
    sets = [argv[i + 1] for i, a in enumerate(argv) if a == "-S"]
    assert (
        sets[0]
        == "loader.exclude_robot_tasks=[bread_bucket,banana_plate,toy_bear_box,press_stapler,close_laptop]"
    )
    assert sets[-4:] == [
        "loader.tasks=[bread_bucket,bread_pad]",
        "evaluate.tasks=[bread_bucket]",
        "train.seed=1",
        "finetune.seed=1",
    ]
    assert argv[-1] == "evaluate"
    few = queue_command(experiment("scratch-20"), 0)
    assert "finetune.from_scratch=true" in few and "finetune.shots=20" in few
    assert few[-1] == "experiments/dvc.yaml:evaluate_finetuned"


def test_the_set_is_seed_major_and_rows_select_their_experiments() -> None:
    every = queue_commands()
    assert len(every) == len(EXPERIMENTS) * len(SEEDS)
    assert [argv[5] for argv in every[:2]] == ["zero-shot-s0", "human-only-s0"]
    names = [argv[5] for argv in every]
    # every finetuning run after every training run: its training comes from the run cache
    first_finetuned = min(i for i, argv in enumerate(every) if argv[-1].endswith("evaluate_finetuned"))
    assert all(argv[-1] == "evaluate" for argv in every[:first_finetuned])
    assert names[first_finetuned : first_finetuned + 2] == ["few-shot-5-s0", "scratch-5-s0"]
    assert names.index("robot-only-s2") < first_finetuned
    chosen = experiments_for_rows(["bucket-all", "cotrained-robot", "robot-only"])
    assert [e.name for e in chosen] == ["zero-shot", "robot-only"]


def test_values_parse_back_as_yaml() -> None:
    for _, value in (*PAPER_SIM.data, *PAPER_SIM.run):
        assert yaml.safe_load(yaml_value(value)) == value
    assert yaml_value(True) == "true" and yaml_value(None) == "null" and yaml_value(1.0) == "1.0"


def test_the_baseline_must_hold_the_data_preset() -> None:
    good = {"synth": {k.split(".")[1]: v for k, v in PAPER_SIM.data}}
    assert baseline_mismatches(good) == []
    bad = {"synth": {**good["synth"], "episodes": 2}}
    del bad["synth"]["robot_demos"]
    assert baseline_mismatches(bad) == [
        "synth.episodes is 2, paper-sim needs 20",
        "synth.robot_demos is not set, paper-sim needs "
        "{bread_bucket: 20, banana_plate: 20, toy_bear_box: 20, press_stapler: 20, close_laptop: 20}",
    ]


def test_every_override_key_must_exist_in_the_baseline() -> None:
    baseline = {"loader": {"tasks": []}, "evaluate": {"tasks": [], "arrangements": 3}, "train": {}}
    lines = missing_keys(baseline, [experiment("bucket-h")])
    assert (
        lines[0]
        == "loader.exclude_robot_tasks is not in params.yaml (dvc exp run -S overrides existing keys only)"
    )
    assert not any(
        line.startswith(("loader.tasks ", "evaluate.tasks ", "evaluate.arrangements ")) for line in lines
    )
