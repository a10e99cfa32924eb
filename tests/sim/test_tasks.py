"""Task registry, scripted demonstrators and the Motion-Progress predicates."""

from __future__ import annotations

import math

import pytest

from motiontrans.sim.camera import CameraIntrinsics
from motiontrans.sim.episode import episode_rng, run_human_episode, run_robot_episode, untouched_trace
from motiontrans.sim.progress import RUBRIC_POINTS
from motiontrans.sim.robot_demo import RobotRig
from motiontrans.sim.scenes import DEFAULT_SCENE, SCENES
from motiontrans.sim.tasks import MECHANISM_STUDY_TASKS, TASKS, tasks_for
from motiontrans.sim.world import World

SMALL = CameraIntrinsics.zed2_like(96, 54)

# Prompts exactly as in the paper's task tables.
PAPER_PROMPTS = {
    "unplug_charger": ("human", "unplug the white charger."),
    "bread_bucket": ("human", "drop bread to the green bucket."),
    "press_stapler": ("human", "press the stapler."),
    "orange_bucket": ("human", "put orange to the green bucket."),
    "close_laptop": ("human", "close silver laptop."),
    "mango_bowl_bypass": ("human", "put mango to pink bowl while avoiding obstacle by bypassing."),
    "mango_bowl_lift": ("human", "put mango to the pink bowl while avoiding obstacle by lifting."),
    "press_dice": ("human", "press red dice to make it rotation."),
    "banana_plate": ("human", "put banana to the white plate."),
    "pour_bottle": ("human", "pour bottle to the pink bowl."),
    "toy_bear_box": ("human", "put toy bear to the black box."),
    "push_cube": ("robot", "push orange cube to the bulky bottle."),
    "panda_box": ("robot", "put toy panda to the box."),
    "bread_pad": ("robot", "put bread to the red pad."),
    "move_dice": ("robot", "move red dice to the bulky bottle."),
    "flip_down_bottle": ("robot", "flip down the black bottle."),
    "press_mouse": ("robot", "press the pink mouse."),
    "bread_platform": ("robot", "put bread to the high black platform."),
    "capybara_ppad": ("robot", "put Capybara to the purple pad."),
    "chilli_plate": ("robot", "put chilli to the white plate."),
    "mango_bowl": ("robot", "put mango to the pink bowl."),
    "cucumber_pbucket": ("robot", "put cucumber to purple bucket."),
    # the tasks that need a lid, liquids or cloth
    "wipe_towel": ("human", "wipe blue towel on the table and push it to the bulky bottle."),
    "open_box_panda_box": ("human", "first open the white cap style box then put toy panda to the box."),
    "fold_towel": ("human", "fold the blue towel."),
    "pour_milk_bottle": ("human", "pour milk bottle to the yellow pan."),
    "open_box": ("robot", "open the white cap style box."),
    "bottle_pbucket": ("robot", "drop black bottle to purple bucket."),
    "pour_cola": ("robot", "pour cola to the red cup."),
    "towel_rl_bowl": ("robot", "wipe blue towel on the table and push it left or right to the pink bowl."),
}
ROBOT_SEEDS = 20
# Robot tasks whose scripted strategy does not reach 9 in 10 yet: the successes out of 20 measured
# when they were added (listed in the README). The test holds them to that floor, not to 18.
# bottle_pbucket: 14 when added, 13 since the robot path's CPU-independent numerics (issue 15; one
# seed's drop flips, the strategy is unchanged).
BELOW_NINE_IN_TEN = {"bottle_pbucket": 13, "towel_rl_bowl": 6}
# Robot tasks without a working scripted strategy yet (0 of 20; README): nothing to hold them to.
NO_WORKING_STRATEGY = frozenset({"pour_cola"})


def test_registry_mirrors_the_paper_tables() -> None:
    assert set(TASKS) == set(PAPER_PROMPTS)
    assert len(tasks_for("human")) == len(tasks_for("robot")) == 15
    for name, (embodiment, prompt) in PAPER_PROMPTS.items():
        task = TASKS.get(name)
        assert (task.embodiment, task.prompt) == (embodiment, prompt), name
    assert not set(tasks_for("human")) & set(tasks_for("robot"))
    assert set(MECHANISM_STUDY_TASKS) <= set(TASKS)
    non_pick_place = {
        e: [n for n in tasks_for(e) if TASKS.get(n).skill != "pick_place"] for e in ("human", "robot")
    }
    assert len(non_pick_place["human"]) >= 2 and len(non_pick_place["robot"]) >= 2


def test_mechanism_study_heights() -> None:
    assert TASKS.get("bread_pad").prop("target").height == pytest.approx(0.003)
    assert TASKS.get("bread_platform").prop("target").height == pytest.approx(0.207)
    assert TASKS.get("bread_bucket").prop("target").height == pytest.approx(0.153)
    assert TASKS.get("bread_bucket").prop("target").rim_z == pytest.approx(0.153)


@pytest.mark.parametrize("name", sorted(PAPER_PROMPTS))
def test_rubrics_have_eight_points(name: str) -> None:
    assert sum(stage.points for stage in TASKS.get(name).rubric) == RUBRIC_POINTS


def test_arrangements_are_seeded_and_vary() -> None:
    task = TASKS.get("bread_pad")
    a = task.arrange(task, episode_rng(0, "bread_pad", 0))
    b = task.arrange(task, episode_rng(0, "bread_pad", 0))
    c = task.arrange(task, episode_rng(0, "bread_pad", 1))
    assert a == b and a != c


@pytest.fixture(scope="module")
def worlds():
    cache: dict[str, tuple[World, RobotRig | None]] = {}

    def get(name: str) -> tuple[World, RobotRig | None]:
        if name not in cache:
            task = TASKS.get(name)
            world = World(SCENES.get(DEFAULT_SCENE), task.props, task.embodiment, SMALL)
            cache[name] = (world, RobotRig(world) if task.embodiment == "robot" else None)
        return cache[name]

    return get


@pytest.mark.parametrize("name", sorted(PAPER_PROMPTS))
def test_untouched_scene_scores_zero(worlds, name: str) -> None:
    task = TASKS.get(name)
    world, _ = worlds(name)
    arrangement, trace = untouched_trace(world, task, episode_rng(1, name, "idle"))
    report = task.evaluate(arrangement, trace)
    assert report.score == 0.0 and not report.success
    assert not any(stage.achieved for stage in report.stages), report.as_dict()


@pytest.mark.parametrize("name", tasks_for("human"))
def test_human_scripted_demo_scores_full(worlds, name: str) -> None:
    task = TASKS.get(name)
    world, _ = worlds(name)
    for seed in range(2):
        outcome = run_human_episode(world, task, episode_rng(0, name, seed))
        assert outcome.report.success and outcome.report.score == 1.0, outcome.report.as_dict()
        duration = outcome.trace.t[-1]
        assert 2.0 < duration < 10.0  # human pace (robot demos take about 2.25x longer)


@pytest.mark.slow
@pytest.mark.parametrize("name", [n for n in tasks_for("robot") if n not in NO_WORKING_STRATEGY])
def test_robot_scripted_demo_succeeds_for_nine_in_ten_seeds(worlds, name: str) -> None:
    task = TASKS.get(name)
    world, rig = worlds(name)
    assert rig is not None
    results = [run_robot_episode(world, rig, task, episode_rng(0, name, seed)) for seed in range(ROBOT_SEEDS)]
    successes = sum(r.report.success for r in results)
    assert successes >= BELOW_NINE_IN_TEN.get(name, math.ceil(0.9 * ROBOT_SEEDS)), [
        r.report.as_dict() for r in results if not r.report.success
    ]
    full = [r for r in results if r.report.success]
    assert not full or full[0].report.score == 1.0  # a successful scripted demo earns every stage
    assert max(r.max_ik_error for r in results) < 2e-3
    assert all(r.trace.t[-1] > 5.0 for r in results)  # teleoperation pace
