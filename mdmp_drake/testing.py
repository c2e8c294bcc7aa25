"""Inputs for tests and benchmarks that the package itself does not ship.

``Unicycle_`` is a user's robot as the custom_robot notebook writes one: a differential-drive
LeafSystem that ``RecedingHorizonProgram(scene, system=...)`` takes in place of the scene's
model. The tests and benchmarks of the program contract and of the RTI step use it to check that
a robot the package does not know goes through every phase. ``comb_path`` is the SVG path of a
comb-shaped wall, the case that once made the namosim importer's convex split cubic.
"""

import numpy as np
from pydrake.math import cos, sin
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from mdmp_drake.systems import RobotParams


@TemplateSystem.define("Unicycle_")
def Unicycle_(T):
    """A differential-drive robot: state (x, y, theta) in (m, m, rad), input (v, omega) in
    (m/s, rad/s); continuous, x' = v cos(theta), y' = v sin(theta), theta' = omega."""

    class Impl(LeafSystem_[T]):
        STATE_NAMES = ("x", "y", "theta")
        INPUT_NAMES = ("v", "omega")

        def _construct(self, params=None, converter=None):
            LeafSystem_[T].__init__(self, converter=converter)
            self._params = RobotParams() if params is None else params
            self.DeclareVectorInputPort("u", 2)
            self.DeclareStateOutputPort("x", self.DeclareContinuousState(3))

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.params(), converter=converter)

        def params(self):
            return self._params

        def num_inputs(self):
            return 2

        def num_states(self):
            return 3

        def is_discrete(self):
            return False

        def time_step(self):
            return float(self._params.time_step)

        def control_lower(self):
            return np.asarray(self._params.lower, float)

        def control_upper(self):
            return np.asarray(self._params.upper, float)

        def DoCalcTimeDerivatives(self, context, derivatives):
            x = context.get_continuous_state_vector().CopyToVector()
            u = self.get_input_port(0).Eval(context)
            derivatives.get_mutable_vector().SetFromVector(
                np.array([u[0] * cos(x[2]), u[0] * sin(x[2]), u[1]]))

    return Impl


def comb_path(teeth: int) -> str:
    """SVG path data (cm, y down) of a wall of ``teeth`` teeth 2 cm wide and 2 cm apart on a
    spine, as one path."""
    d = ["M 10,150 H " + str(10 + 4 * teeth) + " V 130"]
    for k in reversed(range(teeth)):
        x = 10 + 4 * k
        d.append(f"H {x + 2} V 100 H {x} V 130")
    return " ".join(d) + " Z"
