"""The table Diagram linearized exactly by Drake's automatic differentiation.

The Diagram built by :func:`ttdesign.models.diagram.build_table_diagram` in ``analysis`` mode is a
difference equation (every system discrete at the servo period, the gimbal plant integrated
by ``DiscreteTimeApproximation``). Drake's ``Linearize`` refuses a Diagram with several discrete
state groups, so this module does what it does internally: the Diagram is converted to
AutoDiffXd, every state and exported input is seeded, one periodic discrete update and the
exported outputs are evaluated, and the derivatives are read off:

    x+ = A x + B u,    y = C x + D u     (deviations from the operating point, SI)

No second model of the loop is written anywhere: A, B, C, D are the Jacobians of the very
systems the simulation runs. :func:`stable_part` drops the modes the inputs cannot
reach (a held bearing anchor has eigenvalue exactly one), so Lyapunov equations and frequency
responses are well posed.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
from pydrake.autodiffutils import AutoDiffXd
from scipy import linalg

from ttdesign.models.diagram import TableDiagram, build_table_diagram, retune, set_operating_point
from ttdesign.models.params import TableModel

__all__ = [
    "LinearModel",
    "Linearizer",
    "MarginalModeError",
    "linearize_table",
    "jacobians",
    "discrete_lyapunov",
    "simulate_linear",
    "LinearStepper",
    "reduced",
    "stable_part",
    "impulse_response",
    "l1_gain",
    "minimal_realization",
]

#: Relative tolerance of the rank decisions of :func:`minimal_realization`.
RANK_TOLERANCE = 1e-10


@dataclasses.dataclass
class LinearModel:
    """Discrete linear model ``x+ = A x + B u, y = C x + D u`` at the servo period."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    period: float
    input_names: list[str]
    output_names: list[str]

    def input_index(self, name: str) -> int:
        """The index of input ``name``.

        Parameters
        ----------
        name : str
            An input name.

        Returns
        -------
        int
            Its index.
        """
        return self.input_names.index(name)

    def output_index(self, name: str) -> int:
        """The index of output ``name``.

        Parameters
        ----------
        name : str
            An output name.

        Returns
        -------
        int
            Its index.
        """
        return self.output_names.index(name)

    def select(self, inputs: Sequence[str], outputs: Sequence[str]) -> LinearModel:
        """The same model restricted to some inputs and outputs (by name).

        Parameters
        ----------
        inputs : Sequence[str]
            Input names kept, in this order.
        outputs : Sequence[str]
            Output names kept, in this order.

        Returns
        -------
        LinearModel
            The restricted model.
        """
        bi = [self.input_index(n) for n in inputs]
        ci = [self.output_index(n) for n in outputs]
        return LinearModel(
            self.A,
            self.B[:, bi],
            self.C[ci],
            self.D[np.ix_(ci, bi)],
            self.period,
            list(inputs),
            list(outputs),
        )

    def frequency_response(self, omega: float | Sequence[float] | np.ndarray) -> np.ndarray:
        """``H(e^{j w T}) = C (zI - A)^-1 B + D`` for angular frequencies ``omega`` (rad/s);
        shape (len(omega), outputs, inputs). Frequencies above Nyquist alias, as sampling does.

        Parameters
        ----------
        omega : float | Sequence[float] | np.ndarray
            Angular frequencies (rad/s).

        Returns
        -------
        numpy.ndarray
            Complex, shape (len(omega), outputs, inputs).
        """
        omega = np.atleast_1d(np.asarray(omega, dtype=float))
        n = self.A.shape[0]
        out = np.empty((omega.size, self.C.shape[0], self.B.shape[1]), dtype=complex)
        eye = np.eye(n)
        for start in range(0, omega.size, 64):  # batched solves, bounded memory
            z = np.exp(1j * omega[start : start + 64] * self.period)
            x = np.linalg.solve(z[:, None, None] * eye - self.A, np.broadcast_to(self.B, (z.size, *self.B.shape)))
            out[start : start + z.size] = self.C @ x + self.D
        return out

    def siso_response(self, omega: float | np.ndarray) -> np.ndarray:
        """The frequency response of a one-input, one-output model at ``omega`` (rad/s), from
        its eigendecomposition (after balancing): ``H = d + sum_i r_i / (z - lambda_i)``, a few
        operations per frequency. The decomposition is checked against the direct solve at
        three frequencies once; where it is not accurate to 1e-10 the direct solve is used.

        Parameters
        ----------
        omega : float | np.ndarray
            Angular frequencies (rad/s).

        Returns
        -------
        numpy.ndarray
            Complex, shape (len(omega),).
        """
        omega = np.atleast_1d(np.asarray(omega, dtype=float))
        if self.__dict__.get("_modal") is None:
            self._modal = _modal_form(self)
        poles, residues, d = self._modal
        if poles is None:
            return self.frequency_response(omega)[:, 0, 0]
        z = np.exp(1j * omega * self.period)
        return d + (residues[None, :] / (z[:, None] - poles[None, :])).sum(axis=1)

    def spectral_radius(self) -> float:
        """Largest eigenvalue magnitude of A (computed once per model: its matrices are not changed).

        Returns
        -------
        float
            The radius.
        """
        if self.__dict__.get("_radius") is None:
            self._radius = float(np.abs(np.linalg.eigvals(self.A)).max()) if self.A.size else 0.0
        return self._radius


def _modal_form(model: LinearModel):
    """``(poles, residues, d)`` of a SISO model, or ``(None, None, None)`` if inaccurate."""
    a, b, c, d = model.A, model.B[:, 0], model.C[0], complex(model.D[0, 0])
    balanced, scale = linalg.matrix_balance(a, permute=False, separate=True)
    s = scale[0]
    poles, vectors = linalg.eig(balanced)
    try:
        right = np.linalg.solve(vectors, b / s)
    except np.linalg.LinAlgError:
        return None, None, None
    residues = ((c * s) @ vectors) * right
    probe = np.array([1e-2, 1.0, 0.5 * math.pi / model.period])
    z = np.exp(1j * probe * model.period)
    modal = d + (residues[None, :] / (z[:, None] - poles[None, :])).sum(axis=1)
    direct = model.frequency_response(probe)[:, 0, 0]
    if np.abs(modal - direct).max() > 1e-10 * max(np.abs(direct).max(), 1e-300):
        return None, None, None
    return poles, residues, d


def _group_sizes(context) -> list[int]:
    ds = context.get_discrete_state()
    return [ds.get_vector(i).size() for i in range(ds.num_groups())]


class Linearizer:
    """Exact linear models of one analysis Diagram at any number of operating points.

    The Diagram and its AutoDiffXd conversion are built once; each :meth:`at` only resets the
    context, so a sweep costs one seeded discrete update per point.
    """

    def __init__(self, table: TableDiagram):
        if table.mode != "analysis":
            raise ValueError("linearize the analysis-mode Diagram (every input exported)")
        self.table = table
        self.context = table.diagram.CreateDefaultContext()
        self._ad = table.diagram.ToAutoDiffXd()
        self._ad_context = self._ad.CreateDefaultContext()
        self._sizes = _group_sizes(self.context)
        inputs = [table.diagram.get_input_port(i) for i in range(table.diagram.num_input_ports())]
        self.input_names = [
            p.get_name() if p.size() == 1 else f"{p.get_name()}[{j}]" for p in inputs for j in range(p.size())
        ]
        self.output_names = [
            self._ad.get_output_port(i).get_name()
            if self._ad.get_output_port(i).size() == 1
            else f"{self._ad.get_output_port(i).get_name()}[{j}]"
            for i in range(self._ad.num_output_ports())
            for j in range(self._ad.get_output_port(i).size())
        ]
        self._n = sum(self._sizes)
        self._m = sum(p.size() for p in inputs)

    def retune(self, model: TableModel) -> None:
        """Give the Diagram (and its AutoDiff copy) the servo and estimator of ``model``.

        Parameters
        ----------
        model : TableModel
            The table model with the new loops.
        """
        retune(self.table, model, [self._ad])

    def at(self, angles: Sequence[float], rates: Sequence[float]) -> LinearModel:
        """The linear model at the steady operating point (``angles`` rad, ``rates`` rad/s).

        Parameters
        ----------
        angles : Sequence[float]
            Gimbal angles (rad).
        rates : Sequence[float]
            Gimbal rates (rad/s).

        Returns
        -------
        LinearModel
            The linear model.
        """
        set_operating_point(self.table, self.context, angles, rates)
        return self.of_context(self.context)

    def of_context(self, context) -> LinearModel:
        """The linear model at ``context`` (every exported input fixed).

        Parameters
        ----------
        context : pydrake.systems.framework.Context
            The Diagram's root context.

        Returns
        -------
        LinearModel
            The linear model.
        """
        diagram, ad, ad_context = self.table.diagram, self._ad, self._ad_context
        n, m = self._n, self._m
        total = n + m
        eye = np.eye(total)
        ad_context.SetTimeStateAndParametersFrom(context)
        ds = context.get_discrete_state()
        ad_ds = ad_context.get_mutable_discrete_state()
        offset = 0
        for g, size in enumerate(self._sizes):
            values = ds.get_vector(g).CopyToVector()
            ad_ds.get_mutable_vector(g).SetFromVector(
                np.array([AutoDiffXd(values[j], eye[offset + j]) for j in range(size)], dtype=object)
            )
            offset += size
        for i in range(diagram.num_input_ports()):
            port = diagram.get_input_port(i)
            values = port.Eval(context)
            seeded = np.array([AutoDiffXd(values[j], eye[offset + j]) for j in range(port.size())], dtype=object)
            ad.get_input_port(i).FixValue(ad_context, seeded)
            offset += port.size()
        update = ad.EvalUniquePeriodicDiscreteUpdate(ad_context)
        zero = np.zeros(total)
        rows = [
            v.derivatives() if v.derivatives().size else zero
            for g in range(update.num_groups())
            for v in update.get_vector(g).CopyToVector()
        ]
        ab = np.array(rows)
        out = [
            v.derivatives() if v.derivatives().size else zero
            for i in range(ad.num_output_ports())
            for v in ad.get_output_port(i).Eval(ad_context)
        ]
        cd = np.array(out)
        period = self.table.model.design.simulation.servo_period
        return LinearModel(
            ab[:, :n],
            ab[:, n:],
            cd[:, :n],
            cd[:, n:],
            period,
            list(self.input_names),
            list(self.output_names),
        )


def jacobians(table: TableDiagram, context) -> LinearModel:
    """``A, B, C, D`` of ``table``'s Diagram at ``context`` (analysis mode: every input exported),
    by Drake's AutoDiffXd.

    Parameters
    ----------
    table : TableDiagram
        An analysis-mode table (:func:`~ttdesign.models.diagram.build_table_diagram`).
    context : Context
        Its root context, on the operating point.

    Returns
    -------
    LinearModel
        The discrete linear model at the servo period, inputs and outputs by their exported names.
    """
    return Linearizer(table).of_context(context)


class MarginalModeError(RuntimeError):
    """The loop has a mode on or outside the unit circle that an input reaches."""


def stable_part(model: LinearModel, margin: float = 1e-9) -> LinearModel:
    """Restrict to the invariant subspace of the modes inside the unit circle.

    A held axis's bearing anchor and bristle anchor are exact unit eigenvalues that no input
    reaches (``Q_u^T B = 0`` for the Schur vectors of those modes), so the state never leaves
    the stable invariant subspace; restricting to it makes the Lyapunov equation and
    ``(zI - A)^-1`` well posed.

    Parameters
    ----------
    model : LinearModel
        The linear model.
    margin : float, optional
        A mode with ``|lambda| >= 1 - margin`` counts as on the unit circle.

    Returns
    -------
    LinearModel
        The model on the stable subspace (same inputs and outputs).

    Raises
    ------
    MarginalModeError
        When a reachable mode is on or outside the unit circle (the loop unstable or marginal),
        naming the input that reaches it.
    """
    a, b = model.A, model.B
    n = a.shape[0]
    limit = 1.0 - margin
    t, z, sdim = linalg.schur(a, output="real", sort=lambda re, im: re * re + im * im < limit * limit)
    q_s, q_u = z[:, :sdim], z[:, sdim:]
    if sdim < n:

        def leak(q: np.ndarray) -> np.ndarray:  # how much of each input reaches the span of q
            return np.abs(q.T @ b).max(axis=0, initial=0.0) / np.maximum(np.abs(b).max(axis=0), 1e-300)

        # Modes strictly outside the circle must not be reached beyond roundoff (1e-7 of B).
        # The exact unit modes (the anchors) get 1e-5: roundoff mixes them with the loop's
        # slowest stable mode as it nears 1 (a 0.05 Hz position loop sits at 1 - 3e-4 and
        # leaks 1.6e-7), while a reachable unstable mode leaks far more (slip rings: 0.08).
        _, z_on, on = linalg.schur(a, output="real", sort=lambda re, im: re * re + im * im <= (1.0 + margin) ** 2)
        outside, unit = leak(z_on[:, on:]), leak(q_u)
        exceeds = np.maximum(outside / 1e-7, unit / 1e-5)
        worst = int(np.argmax(exceeds))
        if exceeds[worst] > 1.0:
            radius = float(np.abs(np.linalg.eigvals(t[sdim:, sdim:])).max())
            raise MarginalModeError(
                f"the loop has a mode with |lambda| = {radius:.9f} (on or outside the unit circle)"
                f" reached by input {model.input_names[worst]}: the servo is unstable at this operating point"
            )
    return LinearModel(
        t[:sdim, :sdim],
        q_s.T @ b,
        model.C @ q_s,
        model.D,
        model.period,
        model.input_names,
        model.output_names,
    )


def _closure(graph: np.ndarray, start: np.ndarray) -> np.ndarray:
    """States reached from ``start`` along the edges ``graph[i, j]`` (j influences i)."""
    seen = start.copy()
    while True:
        grown = seen | graph[:, seen].any(axis=1)
        if (grown == seen).all():
            return seen
        seen = grown


def reduced(model: LinearModel) -> LinearModel:
    """The same input-output map without the states that do not matter to it, exactly:

    1. structurally: states no input reaches or no output sees (a structural zero of A, B or C
       means no path, whatever the values), e.g. a bearing suspension that only moves the wobble;
    2. the exact unit modes no input reaches (the left null space of ``[A - I, B]``: a held
       bearing's hysteresis anchor, a resting ring's stick point). Their left eigenvectors W
       satisfy ``W' A = W'`` and ``W' B = 0``, so the deviation ``W' x`` stays zero and the
       subspace ``W' x = 0`` is invariant: the model is restricted to it (an orthonormal
       basis V, ``V' A V``). Closing any loop around the model keeps them unreachable, so this
       is done once, not per loop.

    Parameters
    ----------
    model : LinearModel
        The linear model.

    Returns
    -------
    LinearModel
        The reduced model (same inputs and outputs).
    """
    a, b, c = model.A, model.B, model.C
    keep = _closure(a != 0.0, np.abs(b).max(axis=1, initial=0.0) > 0.0)
    keep &= _closure(a.T != 0.0, np.abs(c).max(axis=0, initial=0.0) > 0.0)
    idx = np.flatnonzero(keep)
    a, b, c = a[np.ix_(idx, idx)], b[idx], c[:, idx]
    n = a.shape[0]
    m = np.hstack([a - np.eye(n), b])
    # Column scaling does not move the left null space; it makes the tolerance unit-free.
    m = m / np.maximum(np.abs(m).max(axis=0), 1e-300)
    u, s, _ = np.linalg.svd(m)
    null = u[:, np.r_[s, np.zeros(n - s.size)] <= 1e-12 * s.max(initial=1.0)]
    if null.shape[1]:
        # A basis of the complement of the null space, orthonormal.
        q, _ = np.linalg.qr(np.hstack([null, np.eye(n)]))
        v = q[:, null.shape[1] : n]
        a, b, c = v.T @ a @ v, v.T @ b, c @ v
    return LinearModel(a, b, c, model.D, model.period, model.input_names, model.output_names)


def linearize_table(model: TableModel, angles: Sequence[float], rates: Sequence[float]) -> LinearModel:
    """The linear model of the whole table at a steady operating point, inputs the exported
    per-axis commands, noises and feedforwards (the Diagram of Fig. 4 per axis, linearized).

    Parameters
    ----------
    model : TableModel
        The table's components.
    angles : sequence of float
        Gimbal angles (rad): outer, middle, inner.
    rates : sequence of float
        Gimbal rates (rad/s).

    Returns
    -------
    LinearModel
        The discrete linear model at the servo period.
    """
    return Linearizer(build_table_diagram(model, mode="analysis")).at(angles, rates)


def discrete_lyapunov(a: np.ndarray, q: np.ndarray, max_doublings: int = 64) -> np.ndarray:
    """The stationary covariance ``P = sum_k A^k Q A^k^T`` (``A P A^T - P + Q = 0``) of a stable
    discrete system, by Smith's doubling (``P <- P + A^k P A^k^T``, ``A^k <- A^2k``).

    Every step adds a positive semidefinite term, so the small angle block of a state that
    mixes N m and rad keeps its accuracy: here it agrees with the summed squared impulse
    response to 1e-12, where a Bartels-Stewart solve (Drake's RealDiscreteLyapunovEquation)
    was off by up to 7e-4.

    Parameters
    ----------
    a : numpy.ndarray
        The stable state matrix A (n, n).
    q : numpy.ndarray
        The input covariance Q (n, n), positive semidefinite.
    max_doublings : int, optional
        At most this many doublings (2^64 steps).

    Returns
    -------
    numpy.ndarray
        P (n, n), in the units of Q.

    Raises
    ------
    ValueError
        When ``A`` is too close to the unit circle for ``max_doublings`` to converge.
    """
    p = np.array(q, dtype=float)
    power = np.array(a, dtype=float)
    scale = max(float(np.abs(p).max()), 1e-300)
    for _ in range(max_doublings):
        term = power @ p @ power.T
        p = p + term
        power = power @ power
        if float(np.abs(term).max()) <= 1e-17 * scale and float(np.abs(power).max()) < 1e-8:
            return 0.5 * (p + p.T)
        scale = max(float(np.abs(p).max()), scale)
    raise ValueError("discrete Lyapunov sum did not converge: a mode is on or too near the unit circle")


class LinearStepper:
    """``x+ = A x + B u, y = C x + D u`` of ``model`` stepped from any state, lifted by blocks
    of ``block`` steps (``x[k+m] = A^m x[k] + sum A^(m-1-j) B u[k+j]``): a few hundred matrix
    products instead of one Python step per sample. The block matrices are formed once, so a
    stepper serves any number of calls (a long run fed chunk by chunk)."""

    def __init__(self, model: LinearModel, block: int = 64):
        a, b, c, d = model.A, model.B, model.C, model.D
        n, m = a.shape[0], b.shape[1]
        self.block, self.inputs, self.outputs = block, m, c.shape[0]
        # Observability rows C A^i and the block Toeplitz of Markov parameters for one block.
        obs = np.empty((block, c.shape[0], n))
        row = c
        for i in range(block):
            obs[i] = row
            row = row @ a
        markov = np.einsum("ion,nm->iom", obs, b)  # C A^i B
        toeplitz = np.zeros((block, c.shape[0], block, m))
        for i in range(block):
            toeplitz[i, :, i] = d
            for j in range(i):
                toeplitz[i, :, j] = markov[i - 1 - j]
        reach = np.empty((n, block, m))  # A^(block-1-j) B
        vec = b.copy()
        for j in range(block - 1, -1, -1):
            reach[:, j] = vec
            vec = a @ vec
        self._a = a
        self._a_block = np.linalg.matrix_power(a, block)
        self._obs = obs.reshape(block * c.shape[0], n)
        self._toeplitz = toeplitz.reshape(block * c.shape[0], block * m)
        self._reach = reach.reshape(n, block * m)

    def run(self, state: np.ndarray, inputs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Outputs for the input sequence ``inputs`` (steps x inputs) from ``state``, and the
        state after the last step: ``(outputs (steps x outputs), state)``.

        Parameters
        ----------
        state : np.ndarray
            The state at the first step.
        inputs : np.ndarray
            Shape (steps, inputs).

        Returns
        -------
        tuple[np.ndarray, np.ndarray]
            Outputs (steps, outputs) and the state after the last step.
        """
        block, m, p = self.block, self.inputs, self.outputs
        steps = inputs.shape[0]
        out = np.empty((steps, p))
        x = np.array(state, dtype=float)
        for start in range(0, steps, block):
            u = inputs[start : start + block]
            size = u.shape[0]
            if size < block:
                u = np.vstack([u, np.zeros((block - size, m))])
            y = self._obs @ x + self._toeplitz @ u.ravel()
            out[start : start + size] = y.reshape(block, p)[:size]
            if size < block:  # the padding must not move the state: the last steps one by one
                x = self._tail_state(x, u[:size])
            else:
                x = self._a_block @ x + self._reach @ u.ravel()
        return out, x

    def _tail_state(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The state after the ``len(u) < block`` steps of a last, short block:
        ``A^size x + sum_j A^(size-1-j) B u_j``, the ``A^i B`` read from the reach columns."""
        reach = self._reach.reshape(x.size, self.block, self.inputs)
        size = u.shape[0]
        out = np.linalg.matrix_power(self._a, size) @ x
        for j in range(size):
            out = out + reach[:, self.block - size + j] @ u[j]
        return out


def simulate_linear(model: LinearModel, inputs: np.ndarray, block: int = 64) -> np.ndarray:
    """Outputs of ``model`` from rest for an input sequence, lifted by blocks of ``block``
    steps (:class:`LinearStepper`).

    Parameters
    ----------
    model : LinearModel
        The linear model.
    inputs : numpy.ndarray
        The inputs per servo period (steps, inputs), SI.
    block : int, optional
        Steps per block.

    Returns
    -------
    numpy.ndarray
        The outputs (steps, outputs), SI.
    """
    return LinearStepper(model, block).run(np.zeros(model.A.shape[0]), inputs)[0]


def impulse_response(model: LinearModel, steps: int) -> np.ndarray:
    """Markov parameters ``h[0] = D, h[k] = C A^(k-1) B``.

    Parameters
    ----------
    model : LinearModel
        The linear model.
    steps : int
        Number of parameters.

    Returns
    -------
    numpy.ndarray
        Shape (steps, outputs, inputs).
    """
    out = np.empty((steps, model.C.shape[0], model.B.shape[1]))
    out[0] = model.D
    x = model.B.copy()
    for k in range(1, steps):
        out[k] = model.C @ x
        x = model.A @ x
    return out


def l1_gain(model: LinearModel, steps: int) -> np.ndarray:
    """``sum_k |h[k]|`` per output and input: the peak output per unit peak input (any signal).
    ``steps`` must cover the impulse response's decay; the caller checks the tail is small.

    Parameters
    ----------
    model : LinearModel
        The linear model.
    steps : int
        Terms of the impulse response summed.

    Returns
    -------
    numpy.ndarray
        Shape (outputs, inputs): output unit per input unit.
    """
    return np.abs(impulse_response(model, steps)).sum(axis=0)


def _reachable(a: np.ndarray, b: np.ndarray, tol: float) -> np.ndarray:
    """An orthonormal basis of the reachable subspace of ``(a, b)`` (block Arnoldi, deflated)."""
    n = a.shape[0]
    basis = np.zeros((n, 0))
    block = b.copy()
    ref = float(np.linalg.norm(b))
    while block.size and basis.shape[1] < n:
        for _ in range(2):  # orthogonalised twice: no loss of orthogonality
            block = block - basis @ (basis.T @ block)
        u, s, _ = np.linalg.svd(block, full_matrices=False)
        keep = s > tol * max(ref, 1e-300)
        if not keep.any():
            break
        basis = np.hstack([basis, u[:, keep]])
        block = a @ u[:, keep]
        ref = max(ref, float(np.linalg.norm(block)))
    return basis


def minimal_realization(
    a: np.ndarray, b: np.ndarray, c: np.ndarray, tol: float = RANK_TOLERANCE
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A minimal realization of ``c (zI - a)^-1 b``: the states reachable from ``b`` and seen
    by ``c`` (staircase by orthogonal projections, after balancing and with unit input columns
    and output rows so that the tolerance is relative).

    Parameters
    ----------
    a, b, c : numpy.ndarray
        The realization's state, input and output matrices.
    tol : float
        Relative tolerance of the rank decisions.

    Returns
    -------
    tuple of numpy.ndarray
        ``(a, b, c)`` of the minimal realization (the same transfer function).
    """
    _, (scale, _) = linalg.matrix_balance(a, permute=False, separate=True)
    a1, b1, c1 = a * scale[None, :] / scale[:, None], b / scale[:, None], c * scale[None, :]
    cols = np.where(np.linalg.norm(b1, axis=0) > 0, np.linalg.norm(b1, axis=0), 1.0)
    rows = np.where(np.linalg.norm(c1, axis=1) > 0, np.linalg.norm(c1, axis=1), 1.0)
    v = _reachable(a1, b1 / cols, tol)
    a2, b2, c2 = v.T @ a1 @ v, v.T @ b1, c1 @ v
    w = _reachable(a2.T, (c2 / rows[:, None]).T, tol)
    return w.T @ a2 @ w, w.T @ b2, c2 @ w
