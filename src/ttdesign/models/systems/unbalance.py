"""Gravity-unbalance feedforward: the servo's model of the test package's residual unbalance.

The test package is counterbalanced to 1 in-lb (paper, Mechanical Structure); the remaining
gravity torque on each axis is periodic in the gimbal angles. The controller cancels the
share ``fraction`` of it computed from its model (the nominal SDF plant) at the estimated
angles; what is left, ``1 - fraction``, acts on the axes. Double only: it sits outside the
linearized loop, and the closed form treats its residual as a once-per-revolution torque.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import LeafSystem

__all__ = ["UnbalanceParams", "UnbalanceCompensation", "feedforward_torque"]


@dataclasses.dataclass(frozen=True)
class UnbalanceParams:
    """Update period (s) and the fraction of the modelled gravity torque cancelled (0..1).

    The torque varies at most once per revolution (0.56 Hz at 200 deg/s), so updating every
    8 servo periods (128 Hz) follows it closely at an eighth of the cost."""

    period: float
    fraction: float


def feedforward_torque(gravity: Any, params: UnbalanceParams) -> Any:
    """The unbalance feedforward: ``-fraction * gravity``, the share of the modelled gravity torque
    the servo cancels (the rest, ``1 - fraction``, acts on the axes).

    Parameters
    ----------
    gravity : float, numpy.ndarray or Expression
        Modelled gravity torque (N m), one per axis or one axis's.
    params : UnbalanceParams
        The feedforward's parameters (``fraction``).

    Returns
    -------
    float, numpy.ndarray or Expression
        The feedforward torque (N m), as ``gravity``.
    """
    return -params.fraction * gravity


class UnbalanceCompensation(LeafSystem):
    """Input ``estimated_angles`` (3, rad: outer, middle, inner); output ``torque_feedforward``
    (3, N m, held over the servo period) ``= -fraction * tau_gravity(angles)`` from ``model``."""

    def __init__(self, params: UnbalanceParams, model: MultibodyPlant):
        super().__init__()
        self.params = params
        self._model = model
        self._model_context = model.CreateDefaultContext()
        self._angles = self.DeclareVectorInputPort("estimated_angles", 3)
        self._torque = self.DeclareDiscreteState(3)
        self.DeclarePeriodicDiscreteUpdateEvent(params.period, 0.0, self._update)
        self.DeclareStateOutputPort("torque_feedforward", self._torque)

    def feedforward(self, angles: np.ndarray) -> np.ndarray:
        """The feedforward torque (N m) at gimbal angles (rad)."""
        self._model.SetPositions(self._model_context, angles)
        return feedforward_torque(self._model.CalcGravityGeneralizedForces(self._model_context), self.params)

    def set_feedforward(self, root_context, torque: np.ndarray) -> None:
        """Hold ``torque`` (N m) in the root ``context``."""
        self.GetMyMutableContextFromRoot(root_context).get_mutable_discrete_state(0).SetFromVector(torque)

    def _update(self, context, discrete_state):
        if self.params.fraction == 0.0:
            return
        discrete_state.get_mutable_vector(self._torque).SetFromVector(self.feedforward(self._angles.Eval(context)))
