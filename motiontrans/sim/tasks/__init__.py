"""The task registry: the paper's human and robot tasks, rebuilt from primitive props.

Each :class:`Task` has the paper's name (snake_case), its prompt exactly as in the paper's task
tables, the embodiment that demonstrates it (human and robot tasks never overlap, as in the paper),
an arrangement randomiser, a scripted demonstrator (an embodiment-neutral plan, see
:mod:`motiontrans.sim.motion`) and its Motion-Progress rubric. Human-task rubrics follow the
paper's table; robot tasks, which have no published rubric, get analogous ones (pick-place:
reach 1, grasp 2, reach-put 2, put 2, good put height 1; press/push: reach 2, contact 2, progress
2, finish 2). Predicates read only the :class:`~motiontrans.sim.progress.Trace`, never the
demonstrator, so a policy rollout is scored the same way.

The mechanism-study set is here: robot ``bread_pad`` (pad 0.3 cm high), robot ``bread_platform``
(20.7 cm), human ``bread_bucket`` (bucket 15.3 cm), robot ``mango_bowl`` and ``capybara_ppad``,
human ``banana_plate`` and ``toy_bear_box``.

Layout, one module per task family:

- :mod:`~motiontrans.sim.tasks.base`: :class:`Task`, :class:`Arrangement`, :class:`Plan`, the
  embodiment :class:`Style` s and the registry :data:`TASKS`;
- :mod:`~motiontrans.sim.tasks.common`: arrangement sampling, shared plan pieces, trace predicates,
  and :func:`~motiontrans.sim.tasks.common.per_embodiment`: a demonstrator with a strategy per
  embodiment where the person's kinematic plan does not work for the robot in physics (the robot's
  strategy is what the scripted robot demos and the evaluation's ``scripted`` policy run);
- :mod:`~motiontrans.sim.tasks.pick_place`, :mod:`~motiontrans.sim.tasks.press` (pressing and the
  laptop), :mod:`~motiontrans.sim.tasks.push` (pushing and flipping), :mod:`~motiontrans.sim.tasks.unplug`,
  :mod:`~motiontrans.sim.tasks.pour`: each family's arrangement, demonstrator and rubric;
- :mod:`~motiontrans.sim.tasks.catalog`: every task, registered in the paper's table order (importing
  this package registers them all).
"""

from motiontrans.sim.tasks.base import (
    HUMAN_STYLE,
    REACH_DISTANCE,
    ROBOT_STYLE,
    STYLES,
    TASKS,
    WORK_X,
    WORK_Y,
    Arrangement,
    Plan,
    Style,
    Task,
    TaskEmbodiment,
    register,
    tasks_for,
)
from motiontrans.sim.tasks.catalog import MECHANISM_STUDY_TASKS
from motiontrans.sim.tasks.common import Slot, sample_slots
from motiontrans.sim.tasks.pick_place import PickPlaceSpec, pick_place_task
from motiontrans.sim.tasks.push import PushSpec, push_task

__all__ = [
    "HUMAN_STYLE",
    "MECHANISM_STUDY_TASKS",
    "REACH_DISTANCE",
    "ROBOT_STYLE",
    "STYLES",
    "TASKS",
    "WORK_X",
    "WORK_Y",
    "Arrangement",
    "PickPlaceSpec",
    "Plan",
    "PushSpec",
    "Slot",
    "Style",
    "Task",
    "TaskEmbodiment",
    "pick_place_task",
    "push_task",
    "register",
    "sample_slots",
    "tasks_for",
]
