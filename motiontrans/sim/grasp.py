"""The grasp assist: the one rule that decides when the simulated hand holds a prop.

Primitive-geometry hands do not hold objects reliably by friction alone, so the simulator uses an
explicit, documented assist. **The same rule is used for scripted demonstrations and for policy
evaluation** (``GRASP_RULE`` is the default everywhere; do not tune it per task):

1. *Attach*: a movable prop becomes held when, at a control tick, no prop is held yet, the hand's
   **commanded closure** (mean of the four finger commands over their range, see
   :func:`robot_closure`) is at least ``close_threshold``, and the prop is within
   ``contact_distance`` of a **thumb** geom *and* of a **finger or palm** geom (an opposing
   pinch/power grasp; a single finger touching it, e.g. while pressing, never attaches).
2. *Hold*: a weld equality between the hand body and the prop is activated with the relative pose
   of that moment, so the prop moves rigidly with the hand. Contacts stay on (the force-limited
   fingers rest on the prop's surface) unless ``disable_hand_contacts`` is set.
3. *Release*: when the commanded closure drops to ``release_threshold`` or below, the weld is
   deactivated and the prop falls or rests under physics.

The closure is the command (what the operator or the policy asks for), not the measured joints:
fingers stopped by an object never reach their target, and the command is what a learned policy
controls.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from motiontrans.robots.portable import matmul, norm
from motiontrans.sim.world import World


@dataclass(frozen=True)
class GraspRule:
    close_threshold: float = 0.3
    release_threshold: float = 0.2
    contact_distance: float = 0.006  # m between surfaces
    # Only props whose origin is this close to the hand body are checked (cheap pre-filter).
    search_radius: float = 0.35
    disable_hand_contacts: bool = False


GRASP_RULE = GraspRule()

# Robot finger command range used for the closure (rad); see motiontrans.robots.params.
FINGER_RANGE = 1.47


def robot_closure(hand_cmd: np.ndarray) -> float:
    """Closure in [0, 1] of a canonical-order Inspire command (pinky, ring, middle, index, ...)."""
    q = hand_cmd
    value = (float(q[0]) + float(q[1]) + float(q[2]) + float(q[3])) / (4.0 * FINGER_RANGE)
    return min(max(value, 0.0), 1.0)


class GraspAssist:
    """Applies :class:`GraspRule` to one world. ``thumb_geoms``/``other_geoms``: hand geom ids."""

    def __init__(
        self, world: World, thumb_geoms: np.ndarray, other_geoms: np.ndarray, rule: GraspRule = GRASP_RULE
    ) -> None:
        import mujoco

        self._mj = mujoco
        self.world = world
        self.rule = rule
        self.thumb_geoms = np.asarray(thumb_geoms, dtype=np.int64)
        self.other_geoms = np.asarray(other_geoms, dtype=np.int64)
        self.held: str | None = None
        self.candidates = [name for name in world.weld_id]
        self._fromto = np.zeros(6)

    def reset(self) -> None:
        self.held = None

    def _near(self, hand_geoms: np.ndarray, prop_geoms: np.ndarray) -> bool:
        m, d = self.world.model, self.world.data
        limit = self.rule.contact_distance
        for g1 in hand_geoms:
            for g2 in prop_geoms:
                if m.geom_contype[g2] == 0 and m.geom_conaffinity[g2] == 0:
                    continue
                if self._mj.mj_geomDistance(m, d, int(g1), int(g2), limit, self._fromto) < limit:
                    return True
        return False

    def touching(self, prop: str) -> tuple[bool, bool]:
        """(thumb near, finger/palm near) for a prop, at the current state."""
        geoms = self.world.prop_geoms[prop]
        return self._near(self.thumb_geoms, geoms), self._near(self.other_geoms, geoms)

    def update(self, closure: float) -> str | None:
        """Apply the rule once (after ``mj_forward``/``mj_step``); returns the held prop or None."""
        w, rule = self.world, self.rule
        if self.held is not None:
            if closure <= rule.release_threshold:
                w.data.eq_active[w.weld_id[self.held]] = 0
                if rule.disable_hand_contacts:
                    w.set_prop_held_collision(self.held, False)
                self.held = None
            return self.held
        if closure < rule.close_threshold:
            return None
        hand_pos = w.data.xpos[w.hand_body_id]
        for name in self.candidates:
            if norm(w.data.xpos[w.body_id[name]] - hand_pos) > rule.search_radius:
                continue
            thumb, other = self.touching(name)
            if thumb and other:
                self._attach(name)
                break
        return self.held

    def _attach(self, name: str) -> None:
        w = self.world
        hb, pb = w.hand_body_id, w.body_id[name]
        Ra = w.data.xmat[hb].reshape(3, 3)
        Rb = w.data.xmat[pb].reshape(3, 3)
        # portable products (no BLAS): the weld's relative pose must be the same bits on every CPU
        rel_p = matmul(Ra.T, w.data.xpos[pb] - w.data.xpos[hb])
        x, y, z, qw = Rotation.from_matrix(matmul(Ra.T, Rb)).as_quat()
        eid = w.weld_id[name]
        # Weld data: anchor (3), relpose position (3), relpose quaternion wxyz (4), torque scale, ...
        w.model.eq_data[eid, 0:3] = 0.0
        w.model.eq_data[eid, 3:6] = rel_p
        w.model.eq_data[eid, 6:10] = (qw, x, y, z)
        w.data.eq_active[eid] = 1
        if self.rule.disable_hand_contacts:
            w.set_prop_held_collision(name, True)
        self.held = name
