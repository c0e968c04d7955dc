"""A simulator for Diagrams that tick: every discrete update at one period, nothing continuous.

Drake's ``Simulator`` applies a step's discrete updates leaf by leaf, and each leaf's new
state starts its own walk through the dependents it invalidates: with the fast table's 13
leaves that hold state in one closed loop, those walks and the search for the next event
time are a large share of what a servo period costs (docs/measurements.md). A Diagram whose
discrete updates all share one period at offset zero
(``GetUniquePeriodicDiscreteUpdateAttribute``) and which has no continuous state can instead
be stepped as its difference equation: every leaf's update computed from the state of the
tick into one buffer (as the Simulator does), written back with one ``SetDiscreteState`` (one
change, one walk), then the time moved to the next tick. :class:`TickSimulator` does that,
and runs the publish events it is given (a logger, a loader) where Drake's would run them, so
that its states and logs are the Simulator's to the bit (``tests/test_stepping.py`` checks
it against Drake's).

The updates come from the Diagram's forced discrete update (one call, no event collection to
allocate and search, which ``EvalUniquePeriodicDiscreteUpdate`` does at every call): Drake's
``SymbolicVectorSystem`` and ``AffineSystem`` compute their periodic update there too. A leaf
whose periodic update is a handler of its own (the gimbals' ``DiscreteTimeApproximation``) is
named to the simulator and evaluated through its own ``EvalUniquePeriodicDiscreteUpdate``.

What it does not do, by construction: continuous states, unrestricted updates, witness
functions, per-step events, and publish events other than those it is given (the caller
lists every publisher of the Diagram).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from pydrake.systems.framework import Context, Diagram, System
from pydrake.systems.primitives import AffineSystem, SymbolicVectorSystem

__all__ = ["TickSimulator", "tick_period"]


def tick_period(diagram: Diagram) -> float | None:
    """The one period (s) of every discrete update of ``diagram`` at offset zero, or None when
    it has continuous state, no discrete update, several periods or an offset."""
    if diagram.num_continuous_states():
        return None
    attribute = diagram.GetUniquePeriodicDiscreteUpdateAttribute()
    if attribute is None or attribute.offset_sec() != 0.0:
        return None
    return attribute.period_sec()


def _is_power_of_two(n: int) -> bool:
    return n > 0 and n & (n - 1) == 0


class TickSimulator:
    """Steps ``diagram`` tick by tick with the meaning of Drake's ``Simulator``.

    ``publishers``: each ``(system, period)`` of the Diagram with a periodic publish event
    (period in s, a power-of-two multiple of the tick, so that Drake's event times of the two
    periods coincide), in the Diagram's order (the order Drake runs them at a common time);
    each system must also declare a forced publish event that does the same (Drake's
    ``VectorLogSink`` does). The interface is the part of ``Simulator`` the simulation code
    uses: ``get_context``, ``get_mutable_context``, ``Initialize``, ``AdvanceTo``.

    ``handlers``: the leaves with discrete state whose periodic update is a handler of their
    own, not also their forced update; every other leaf with discrete state must be a
    ``SymbolicVectorSystem`` or an ``AffineSystem`` (whose forced update is the periodic one)."""

    def __init__(
        self, diagram: Diagram, publishers: Sequence[tuple[System, float]] = (), handlers: Sequence[System] = ()
    ):
        period = tick_period(diagram)
        if period is None:
            raise ValueError(
                "a tick simulator needs a Diagram without continuous state whose discrete updates all share "
                "one period at offset zero"
            )
        self.period = period
        self._diagram = diagram
        self._context = diagram.CreateDefaultContext()
        self._publish_calls = []  # (forced publish, period in ticks, the system's context)
        for system, publish_period in publishers:
            every = round(publish_period / period)
            if not _is_power_of_two(every) or every * period != publish_period:
                raise ValueError(
                    f"{system.get_name()}: publish period {publish_period} s is not a power-of-two multiple "
                    f"of the tick {period} s"
                )
            self._publish_calls.append((system.ForcedPublish, every, system.GetMyContextFromRoot(self._context)))
        self._buffer = diagram.AllocateDiscreteVariables()
        self._handled = []
        group = 0
        for leaf in diagram.GetSystems():
            groups = leaf.CreateDefaultContext().num_discrete_state_groups()
            if groups and any(leaf is h for h in handlers):
                targets = [(k, self._buffer.get_mutable_vector(group + k)) for k in range(groups)]
                self._handled.append(
                    (leaf.EvalUniquePeriodicDiscreteUpdate, leaf.GetMyContextFromRoot(self._context), targets)
                )
            elif groups and not isinstance(leaf, (SymbolicVectorSystem, AffineSystem)):
                raise ValueError(f"{leaf.get_name()}: its periodic update may not be its forced one; name it a handler")
            group += groups
        self._bound: list | None = None  # see _copies
        self._next = 0  # index of the next tick, the time of the next events
        self._pending = False  # the discrete updates of the present tick are still to be done

    def get_context(self) -> Context:
        return self._context

    def get_mutable_context(self) -> Context:
        return self._context

    def _publish(self, tick: int) -> None:
        for publish, every, context in self._publish_calls:
            if tick % every == 0:
                publish(context)

    def _copies(self) -> list:
        """``(evaluate, leaf context, [(buffer group, update group)])`` of each handled leaf.
        Its update is a cache entry of the context, evaluated in place, so the references to
        its groups, taken once here, serve every tick (a reference costs a Python object)."""
        if self._bound is None:
            bound = []
            for evaluate, leaf_context, targets in self._handled:
                values = evaluate(leaf_context)
                bound.append((evaluate, leaf_context, [(t, values.get_vector(k)) for k, t in targets]))
            self._bound = bound
        return self._bound

    def _update(self) -> None:
        """Every leaf's update from the present state into the buffer, then into the state."""
        context, buffer = self._context, self._buffer
        self._diagram.CalcForcedDiscreteVariableUpdate(context, buffer)
        for evaluate, leaf_context, pairs in self._copies():
            evaluate(leaf_context)
            for target, source in pairs:
                target.SetFrom(source)
        context.SetDiscreteState(buffer)

    def Initialize(self) -> None:
        """Run the initialization events, then what Drake runs at the start time: the publish
        events due there, the discrete updates due there left for the first step."""
        now = self._context.get_time()
        tick = round(now / self.period)
        self._diagram.ExecuteInitializationEvents(self._context)
        if tick * self.period == now:
            self._next, self._pending = tick, True
            self._publish(tick)
        else:
            self._next = math.ceil(now / self.period)
            self._next += self._next * self.period <= now
            self._pending = False

    def AdvanceTo(self, boundary: float) -> None:
        """Advance to ``boundary`` (s) as Drake's ``Simulator.AdvanceTo`` does: the pending
        updates of the present tick, then tick after tick; a boundary between ticks ends a
        step without events."""
        context, period = self._context, self.period
        if boundary < context.get_time():
            raise ValueError(f"cannot advance to {boundary} s: the time is {context.get_time()} s")
        tick = self._next
        if self._pending:
            self._update()
            tick += 1
        # The loop of _publish and _update written out: a tick costs tens of microseconds, and
        # Python's calls and lookups would be a tenth of it.
        set_time, set_state, buffer = context.SetTime, context.SetDiscreteState, self._buffer
        forced, handled = self._diagram.CalcForcedDiscreteVariableUpdate, self._copies()
        publishers = self._publish_calls
        every_tick = [(publish, publish_context) for publish, every, publish_context in publishers if every == 1]
        # The first tick at which a publisher of a longer period is due again (ticks between
        # need no test); publishers of one period keep the Diagram's order among themselves.
        others = [p for p in publishers if p[1] > 1]
        due = min((-(-tick // every) * every for _, every, _ in others), default=None)
        while True:
            time = tick * period
            if time > boundary:
                if boundary > context.get_time():
                    set_time(boundary)
                self._next, self._pending = tick, False
                return
            set_time(time)
            if tick == due:
                self._publish(tick)
                due = min(-(-(tick + 1) // every) * every for _, every, _ in others)
            else:
                for publish, publish_context in every_tick:
                    publish(publish_context)
            if time >= boundary:
                self._next, self._pending = tick, True
                return
            forced(context, buffer)
            for evaluate, leaf_context, pairs in handled:
                evaluate(leaf_context)
                for target, source in pairs:
                    target.SetFrom(source)
            set_state(buffer)
            tick += 1
