"""Computed-torque feedforward: the torque of the commanded motion from the plant's inverse dynamics.

With all three axes turning, each axis feels the others' motion through the gimbals' coupled
dynamics: ``M(q) qdd + C(q, qd) qd = tau + tau_g(q)``, the bias ``C(q, qd) qd`` holding the
Coriolis, centrifugal and gyroscopic torques (about 0.09 N m at 10 deg/s on every axis). The
servo sees them as disturbances and leaves an angle error the loop's compliance sets. The
controller's model of the table (the nominal SDF plant) gives them in closed form for the
*commanded* motion; feeding them forward leaves only what the model gets wrong and what the
difference between the commanded and the actual motion changes.

Drake's :class:`~pydrake.systems.controllers.InverseDynamics` computes
``tau_id = M(q) qdd_d + C(q, qd) qd - tau_g(q)``; gravity is the unbalance feedforward's job
(its own fraction, :mod:`ttdesign.models.systems.unbalance`), so the gravity term is taken off
again by the same plant's gravity compensation (``-tau_g``). Both are C++ systems: no Python
runs per servo period. The command is exogenous (it does not depend on the loop), so the
linearized loop is the same with or without it.
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.controllers import InverseDynamics
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import MatrixGain, Multiplexer

__all__ = ["ComputedTorqueFeedforward"]


class ComputedTorqueFeedforward(Diagram):
    """``torque_feedforward = M(q) qdd + C(q, qd) qd`` (N m, 3) of the commanded motion.

    Inputs (SI, 3 each, axis order outer, middle, inner): ``commanded_angles`` (rad),
    ``commanded_rates`` (rad/s) and ``commanded_accelerations`` (rad/s^2). ``plant``: the
    controller's model of the gimbals (finalized, continuous; it must outlive the system).
    Direct feedthrough, no state.
    """

    def __init__(self, plant: MultibodyPlant):
        super().__init__()
        n = plant.num_velocities()
        if plant.num_positions() != n:
            raise ValueError("the computed-torque feedforward needs one position per velocity (revolute axes)")
        builder = DiagramBuilder()
        state = builder.AddNamedSystem("commanded state", Multiplexer([n, n]))
        dynamics = builder.AddNamedSystem(
            "inverse dynamics M qdd + C qd - tau_g",
            InverseDynamics(plant, InverseDynamics.InverseDynamicsMode.kInverseDynamics),
        )
        gravity = builder.AddNamedSystem(
            "gravity compensation -tau_g",
            InverseDynamics(plant, InverseDynamics.InverseDynamicsMode.kGravityCompensation),
        )
        both = builder.AddNamedSystem("both", Multiplexer([n, n]))
        difference = builder.AddNamedSystem("less gravity", MatrixGain(np.hstack([np.eye(n), -np.eye(n)])))
        builder.Connect(state.get_output_port(), dynamics.get_input_port_estimated_state())
        builder.Connect(state.get_output_port(), gravity.get_input_port_estimated_state())
        builder.Connect(dynamics.get_output_port_generalized_force(), both.get_input_port(0))
        builder.Connect(gravity.get_output_port_generalized_force(), both.get_input_port(1))
        builder.Connect(both.get_output_port(), difference.get_input_port())
        builder.ExportInput(state.get_input_port(0), "commanded_angles")
        builder.ExportInput(state.get_input_port(1), "commanded_rates")
        builder.ExportInput(dynamics.get_input_port_desired_acceleration(), "commanded_accelerations")
        builder.ExportOutput(difference.get_output_port(), "torque_feedforward")
        builder.BuildInto(self)
