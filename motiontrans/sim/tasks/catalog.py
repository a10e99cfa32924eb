"""The registry: every human and robot task of the paper, registered in the paper's table order
(human tasks first), and the mechanism-study set."""

from __future__ import annotations

import math

from motiontrans.sim import props as P
from motiontrans.sim.tasks.base import WORK_X, Task, TaskEmbodiment, register
from motiontrans.sim.tasks.cloth import (
    FOLD_RUBRIC,
    WIPE_RUBRIC,
    WIPE_SPECS,
    WipeSpec,
    fold_arrange,
    fold_plan,
    fold_stages,
    fold_success,
    wipe_arrange,
    wipe_plan,
    wipe_stages,
    wipe_success,
)
from motiontrans.sim.tasks.common import single_prop_arrange, success_when
from motiontrans.sim.tasks.lid import (
    OPEN_BOX_PANDA_RUBRIC,
    OPEN_BOX_RUBRIC,
    arrange_box_alone,
    arrange_box_and_panda,
    open_box_panda_plan,
    open_box_panda_stages,
    open_box_plan,
    open_box_stages,
    open_box_success,
)
from motiontrans.sim.tasks.liquid import (
    LIQUID_RUBRIC,
    LIQUID_SPECS,
    PARTICLES,
    LiquidSpec,
    liquid_arrange,
    liquid_plan,
    liquid_stages,
    liquid_success,
)
from motiontrans.sim.tasks.pick_place import PICK_SPECS, PickPlaceSpec, pick_place_task
from motiontrans.sim.tasks.pour import POUR_RUBRIC, pour_arrange, pour_plan, pour_stages, pour_success
from motiontrans.sim.tasks.press import (
    DICE_RUBRIC,
    LAPTOP_RUBRIC,
    MOUSE_PRESS_POINT,
    MOUSE_STAGES,
    PRESS_RUBRIC_MOUSE,
    PRESS_RUBRIC_STAPLER,
    STAPLER_OPEN,
    STAPLER_STAGES,
    dice_plan,
    dice_stages,
    dice_success,
    laptop_plan,
    laptop_stages,
    laptop_success,
    press_plan,
    stapler_plan,
)
from motiontrans.sim.tasks.push import (
    FLIP_RUBRIC,
    PushSpec,
    flip_arrange,
    flip_plan,
    flip_stages,
    flip_success,
    push_task,
)
from motiontrans.sim.tasks.unplug import (
    UNPLUG_RUBRIC,
    unplug_arrange,
    unplug_plan,
    unplug_stages,
    unplug_success,
)

GREEN = (0.15, 0.6, 0.25, 1.0)
PURPLE = (0.52, 0.28, 0.68, 1.0)
PINK = (0.95, 0.55, 0.7, 1.0)
WHITE = (0.95, 0.95, 0.95, 1.0)
RED = (0.82, 0.12, 0.12, 1.0)
BLACK = (0.08, 0.08, 0.09, 1.0)
ACROSS = (math.pi / 2 - 0.45, math.pi / 2 + 0.45)  # long axis across the view (graspable across it)

# --- human tasks (paper Table "All 15 human tasks") -------------------------------------------
pick_place_task(
    "bread_bucket",
    "Bread-Bucket",
    "drop bread to the green bucket.",
    "human",
    PickPlaceSpec(P.bread(), P.bucket("green_bucket", GREEN, height=0.153), "drop", object_yaw=ACROSS),
    "bucket",
)
pick_place_task(
    "orange_bucket",
    "Orange-Bucket",
    "put orange to the green bucket.",
    "human",
    PickPlaceSpec(P.orange(), P.bucket("green_bucket", GREEN, height=0.153), "drop", symmetric=True),
    "plate",
)
pick_place_task(
    "banana_plate",
    "Banana-Plate",
    "put banana to the white plate.",
    "human",
    PickPlaceSpec(P.banana(), P.plate("white_plate", WHITE), "place", object_yaw=ACROSS),
    "plate",
)
pick_place_task(
    "toy_bear_box",
    "Toy Bear-Box",
    "put toy bear to the black box.",
    "human",
    PickPlaceSpec(
        P.toy_bear(),
        P.open_box("black_box", BLACK),
        "drop",
        symmetric=True,
        object_yaw=(-math.pi / 2 - 0.5, -math.pi / 2 + 0.5),
    ),
    "box",
)
pick_place_task(
    "mango_bowl_bypass",
    "Mango-Bowl (Bypass)",
    "put mango to pink bowl while avoiding obstacle by bypassing.",
    "human",
    PickPlaceSpec(
        P.mango(),
        P.bowl("pink_bowl", PINK),
        "drop",
        obstacle=P.bulky_bottle("obstacle", (0.3, 0.55, 0.8, 1.0), height=0.22),
        obstacle_mode="bypass",
        object_yaw=ACROSS,
    ),
    "bypass",
)
pick_place_task(
    "mango_bowl_lift",
    "Mango-Bowl (Lift)",
    "put mango to the pink bowl while avoiding obstacle by lifting.",
    "human",
    PickPlaceSpec(
        P.mango(),
        P.bowl("pink_bowl", PINK),
        "drop",
        obstacle=P.platform("obstacle", (0.85, 0.75, 0.3, 1.0), half_size=0.045, height=0.09),
        obstacle_mode="lift",
        object_yaw=ACROSS,
    ),
    "lift",
)
register(
    Task(
        name="press_stapler",
        title="Press Stapler",
        prompt="press the stapler.",
        embodiment="human",
        skill="press",
        props=(P.stapler(),),
        rubric=PRESS_RUBRIC_STAPLER,
        arrange=single_prop_arrange("stapler", 0.1, WORK_X, (-0.12, 0.15), (-0.5, 0.5)),
        plan=stapler_plan,
        stages=STAPLER_STAGES,
        success=success_when(STAPLER_STAGES, "press_down"),
        initial_joints={"stapler_hinge": STAPLER_OPEN},
    )
)
register(
    Task(
        name="close_laptop",
        title="Close Laptop",
        prompt="close silver laptop.",
        embodiment="human",
        skill="articulate",
        props=(P.laptop(),),
        rubric=LAPTOP_RUBRIC,
        arrange=single_prop_arrange("laptop", 0.16, (0.48, 0.56), (-0.08, 0.1), (-0.3, 0.3)),
        plan=laptop_plan,
        stages=laptop_stages,
        success=laptop_success,
        initial_joints={"laptop_hinge": P.LAPTOP_OPEN_ANGLE},
    )
)
register(
    Task(
        name="press_dice",
        title="Press Dice",
        prompt="press red dice to make it rotation.",
        embodiment="human",
        skill="press",
        props=(P.dice(),),
        rubric=DICE_RUBRIC,
        arrange=single_prop_arrange("dice", 0.07, WORK_X, (-0.15, 0.15), (-0.3, 0.3)),
        plan=dice_plan,
        stages=dice_stages,
        success=dice_success,
    )
)
register(
    Task(
        name="unplug_charger",
        title="Unplug Charger",
        prompt="unplug the white charger.",
        embodiment="human",
        skill="unplug",
        props=(P.power_strip(), P.charger()),
        rubric=UNPLUG_RUBRIC,
        arrange=unplug_arrange,
        plan=unplug_plan,
        stages=unplug_stages,
        success=unplug_success,
        roles={"object": "charger"},
    )
)
register(
    Task(
        name="pour_bottle",
        title="Pour Bottle",
        prompt="pour bottle to the pink bowl.",
        embodiment="human",
        skill="pour",
        props=(P.black_bottle("bottle", (0.35, 0.6, 0.85, 1.0)), P.bowl("pink_bowl", PINK)),
        rubric=POUR_RUBRIC,
        arrange=pour_arrange,
        plan=pour_plan,
        stages=pour_stages,
        success=pour_success,
        roles={"object": "bottle", "target": "pink_bowl"},
    )
)

# --- robot tasks (paper Table "All 15 robot tasks") --------------------------------------------
pick_place_task(
    "bread_pad",
    "Bread-Pad",
    "put bread to the red pad.",
    "robot",
    PickPlaceSpec(P.bread(), P.pad("red_pad", RED, height=0.003), "place", object_yaw=ACROSS),
    "plate",
)
pick_place_task(
    "bread_platform",
    "Bread-Platform",
    "put bread to the high black platform.",
    "robot",
    PickPlaceSpec(
        P.bread(),
        P.platform("black_platform", BLACK, height=0.207),
        "place",
        object_yaw=ACROSS,
        target_side="left",
    ),
    "plate",
)
pick_place_task(
    "mango_bowl",
    "Mango-Bowl",
    "put mango to the pink bowl.",
    "robot",
    PickPlaceSpec(P.mango(), P.bowl("pink_bowl", PINK), "drop", object_yaw=ACROSS),
    "plate",
)
pick_place_task(
    "capybara_ppad",
    "Capybara-PPad",
    "put Capybara to the purple pad.",
    "robot",
    PickPlaceSpec(
        P.capybara(), P.pad("purple_pad", PURPLE, half_size=0.08, height=0.006), "place", object_yaw=ACROSS
    ),
    "plate",
)
pick_place_task(
    "chilli_plate",
    "Chilli-Plate",
    "put chilli to the white plate.",
    "robot",
    PickPlaceSpec(P.chilli(), P.plate("white_plate", WHITE), "place", object_yaw=ACROSS, grasp_amount=0.7),
    "plate",
)
pick_place_task(
    "cucumber_pbucket",
    "Cucumber-PBucket",
    "put cucumber to purple bucket.",
    "robot",
    PickPlaceSpec(
        P.cucumber(),
        P.bucket("purple_bucket", PURPLE, radius=0.095, height=0.12),
        "drop",
        object_yaw=(math.pi / 2 - 0.25, math.pi / 2 + 0.25),
        target_side="left",
    ),
    "plate",
)
pick_place_task(
    "panda_box",
    "Panda-Box",
    "put toy panda to the box.",
    "robot",
    PickPlaceSpec(
        P.toy_panda(),
        P.open_box("white_box", WHITE),
        "drop",
        symmetric=True,
        object_yaw=(-math.pi / 2 - 0.5, -math.pi / 2 + 0.5),
    ),
    "plate",
)
register(
    Task(
        name="press_mouse",
        title="Press Mouse",
        prompt="press the pink mouse.",
        embodiment="robot",
        skill="press",
        props=(P.mouse(),),
        rubric=PRESS_RUBRIC_MOUSE,
        arrange=single_prop_arrange("mouse", 0.07, WORK_X, (-0.15, 0.15), (-0.4, 0.4)),
        plan=press_plan("mouse", MOUSE_PRESS_POINT, 0.008, "mouse_press", -0.006, 0.0),
        stages=MOUSE_STAGES,
        success=success_when(MOUSE_STAGES, "press_down"),
    )
)
push_task(
    "push_cube",
    "Push Cube",
    "push orange cube to the bulky bottle.",
    PushSpec(P.cube(), P.bulky_bottle("bulky_bottle", (0.3, 0.55, 0.8, 1.0)), 0.025),
)
push_task(
    "move_dice",
    "Move Dice",
    "move red dice to the bulky bottle.",
    PushSpec(P.dice(half=0.025), P.bulky_bottle("bulky_bottle", (0.3, 0.55, 0.8, 1.0)), 0.025),
)
register(
    Task(
        name="flip_down_bottle",
        title="Flip Down Bottle",
        prompt="flip down the black bottle.",
        embodiment="robot",
        skill="push",
        props=(P.black_bottle(),),
        rubric=FLIP_RUBRIC,
        arrange=flip_arrange,
        plan=flip_plan,
        stages=flip_stages,
        success=flip_success,
    )
)

# --- the tasks that need lids, liquids and cloth (registered after the rigid ones, so the rigid
# tasks' registry order, and everything derived from it, is unchanged) --------------------------
register(
    Task(
        name="open_box_panda_box",
        title="Open Box + Panda-Box",
        prompt="first open the white cap style box then put toy panda to the box.",
        embodiment="human",
        skill="articulate",
        props=(P.lidded_box("white_box", WHITE), P.toy_panda()),
        rubric=OPEN_BOX_PANDA_RUBRIC,
        arrange=arrange_box_and_panda,
        plan=open_box_panda_plan,
        stages=open_box_panda_stages,
        success=success_when(open_box_panda_stages, "put"),
        roles={"object": "toy_panda", "target": "white_box"},
        initial_joints={"white_box_lid": 0.0},
    )
)
PICK_SPECS["open_box_panda_box"] = PickPlaceSpec(
    P.toy_panda(),
    P.lidded_box("white_box", WHITE),
    "drop",
    symmetric=True,
    object_yaw=(-math.pi / 2 - 0.5, -math.pi / 2 + 0.5),
)
register(
    Task(
        name="open_box",
        title="Open Box",
        prompt="open the white cap style box.",
        embodiment="robot",
        skill="articulate",
        props=(P.lidded_box("white_box", WHITE),),
        rubric=OPEN_BOX_RUBRIC,
        arrange=arrange_box_alone,
        plan=open_box_plan,
        stages=open_box_stages,
        success=open_box_success,
        initial_joints={"white_box_lid": 0.0},
    )
)

pick_place_task(
    "bottle_pbucket",
    "Bottle-PBucket",
    "drop black bottle to purple bucket.",
    "robot",
    PickPlaceSpec(
        P.black_bottle(),
        P.bucket("purple_bucket", PURPLE, radius=0.095, height=0.12),
        "drop",
        symmetric=True,
        target_side="left",
        # the 19 cm bottle: from 9 cm above the grasp point the fingers swept its top and knocked it
        approach_height=0.18,
    ),
    "plate",
)


def _liquid_task(name: str, title: str, prompt: str, embodiment: TaskEmbodiment, spec: LiquidSpec) -> None:
    LIQUID_SPECS[name] = spec
    register(
        Task(
            name=name,
            title=title,
            prompt=prompt,
            embodiment=embodiment,
            skill="pour",
            props=(spec.vessel, spec.target, spec.liquid),
            rubric=LIQUID_RUBRIC,
            arrange=liquid_arrange,
            plan=liquid_plan,
            stages=liquid_stages,
            success=liquid_success,
            roles={"object": spec.vessel.name, "target": spec.target.name},
            initial_joints={j: 0.0 for j in spec.liquid.joints},
        )
    )


_liquid_task(
    "pour_milk_bottle",
    "Pour Milk Bottle",
    "pour milk bottle to the yellow pan.",
    "human",
    LiquidSpec(
        P.vessel("milk_bottle", WHITE, radius=0.034),
        P.liquid("milk", WHITE, PARTICLES),
        P.pan("yellow_pan", (0.95, 0.8, 0.15, 1.0)),
    ),
)
_liquid_task(
    "pour_cola",
    "Pour Cola",
    "pour cola to the red cup.",
    "robot",
    LiquidSpec(
        P.vessel("cola", (0.7, 0.05, 0.05, 1.0), radius=0.033),
        P.liquid("cola_liquid", (0.25, 0.12, 0.05, 1.0), PARTICLES),
        P.bucket("red_cup", RED, radius=0.06, height=0.1),
    ),
)

BLUE_TOWEL = P.cloth("towel", (0.2, 0.4, 0.85, 1.0))
TOWEL_JOINTS = {j: 0.0 for j in BLUE_TOWEL.joints}


def _wipe_task(name: str, title: str, prompt: str, embodiment: TaskEmbodiment, spec: WipeSpec) -> None:
    WIPE_SPECS[name] = spec
    register(
        Task(
            name=name,
            title=title,
            prompt=prompt,
            embodiment=embodiment,
            skill="push",
            props=(BLUE_TOWEL, spec.target),
            rubric=WIPE_RUBRIC,
            arrange=wipe_arrange,
            plan=wipe_plan,
            stages=wipe_stages,
            success=wipe_success,
            roles={"object": "towel", "target": spec.target.name},
            initial_joints=TOWEL_JOINTS,
        )
    )


_wipe_task(
    "wipe_towel",
    "Wipe Towel",
    "wipe blue towel on the table and push it to the bulky bottle.",
    "human",
    WipeSpec(P.bulky_bottle("bulky_bottle", (0.3, 0.55, 0.8, 1.0)), 0.16),
)
register(
    Task(
        name="fold_towel",
        title="Fold Towel",
        prompt="fold the blue towel.",
        embodiment="human",
        skill="fold",
        props=(BLUE_TOWEL,),
        rubric=FOLD_RUBRIC,
        arrange=fold_arrange,
        plan=fold_plan,
        stages=fold_stages,
        success=fold_success,
        roles={"object": "towel"},
        initial_joints=TOWEL_JOINTS,
    )
)
_wipe_task(
    "towel_rl_bowl",
    "Towel R/L Bowl",
    "wipe blue towel on the table and push it left or right to the pink bowl.",
    "robot",
    WipeSpec(P.bowl("pink_bowl", PINK), 0.17),
)

MECHANISM_STUDY_TASKS: tuple[str, ...] = (
    "bread_bucket",
    "bread_pad",
    "bread_platform",
    "mango_bowl",
    "capybara_ppad",
    "banana_plate",
    "toy_bear_box",
)
