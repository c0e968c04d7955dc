"""The kinds of the component slots (sensor, bearing, motor, rings), each described once.

:mod:`~ttdesign.models.variants.base` says what every layer asks of a kind and keeps the
register; one module per kind (or per family of alike kinds) answers it. Importing this
package registers the built-in kinds: the Inductosyn and the optical encoder, the magnetic
and the air bearing, Table 8's four motors, roll and slip rings. A kind of your own is one
module that subclasses a base, gives its section class and calls
:func:`~ttdesign.models.variants.base.register`.
"""

from ttdesign.models.variants import bearings, inductosyn, motors, optical_encoder, rings
from ttdesign.models.variants.base import (
    BearingKind,
    Kind,
    KnobSpec,
    MotorKind,
    Option,
    RingKind,
    SensorKind,
    TunableNoise,
    bearing_kind,
    kinds,
    motor_kind,
    register,
    registered,
    ring_kind,
    sensor_kind,
    unregister,
)

__all__ = [
    "BearingKind",
    "Kind",
    "KnobSpec",
    "MotorKind",
    "Option",
    "RingKind",
    "SensorKind",
    "TunableNoise",
    "bearing_kind",
    "bearings",
    "inductosyn",
    "kinds",
    "motor_kind",
    "motors",
    "optical_encoder",
    "register",
    "registered",
    "ring_kind",
    "rings",
    "sensor_kind",
    "unregister",
]
