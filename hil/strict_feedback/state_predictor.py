"""The predictor-based sensor-side ETAC of section 3.3: known parameters, state and input delays.

The plant's state reaches the controller tau_sc after the sensor sends it, and a command
reaches the plant tau_ca after the controller sends it (tau = tau_sc + tau_ca, (3.34)). The
state predictor (3.36)-(3.37),

    X1-hat-dot = X2-hat - K1 e_X1,   X2-hat-dot = Phi(X-hat)^T Theta + G u - K2 e_X2,

runs at the controller, so that X-hat(t) predicts X(t + tau_ca), the state the plant will be
in when a command sent now arrives. (3.40)-(3.41) define the prediction error
e_X = X-hat(t - tau) - X(t - tau_pc); the controller has X only at the instants the sensor sent
it, so it compares each measurement X(t_k), when it arrives, with the prediction made for that
instant, X-hat(t_k - tau_ca), and corrects X-hat at once by (1 - exp(-K h)) e_X, the correction
the continuous term would have made over h, the time since the previous measurement's sample
(capped at tau): chapter 5's resolution for (5.42) (``correction="exponential"``, the default;
docs/errata.md). ``correction="literal"`` pulls by -K (X-hat(t - tau) - X(t_k)) at every sample,
the moving delayed prediction against the held measurement, as (3.36) reads with (3.38). When a
measurement arrives the controller computes (3.59) from the prediction, Z1^ET = X1-hat,
Z2^ET = X2-hat + C1 X1-hat, and sends it. The prediction starts at the first measurement, run
forward over tau with the zero input the plant has had until then.

The smart sensor holds the last state it sent, X^ET = X(t_k) (3.38), and sends the plant's state
when ``SensorTrigger``'s J > 0, with known parameters ((3.61); the product form, as in section
3.2). Without delays the command in force was computed from X^ET and V-dot <= -(1 - zeta) S
wherever J <= 0 (3.63). With delays, section 3.3.4 differentiates V along the predictor's states,
which the sensor does not have; its J is then a trigger on the plant's own motion since the last
transmission. Departures: docs/errata.md, chapter 3.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np

from hil.control.models import rk4
from hil.control.sampling import delay_steps
from hil.strict_feedback.loop import Decision
from hil.strict_feedback.plants import MimoModel
from hil.strict_feedback.sensor_etac import SensorTrigger, law

Correction = Literal["exponential", "literal"]
CORRECTIONS: tuple[str, ...] = get_args(Correction)


@dataclass
class StatePredictor:
    """(3.36)-(3.37) over event-sampled, delayed measurements.

    Parameters
    ----------
    model : the plant's known model
    K1, K2 : the diagonals of the predictor's gains, (n,) [1/s]
    delay : the round-trip delay tau in samples
    dt : the sampling period [s] (RK4 over it, the input held)
    correction : "exponential" or "literal" (module docstring)
    """

    model: MimoModel
    K1: Sequence[float]
    K2: Sequence[float]
    delay: int
    dt: float
    correction: str = "exponential"

    def __post_init__(self) -> None:
        if self.correction not in CORRECTIONS:
            raise ValueError(f"correction {self.correction!r} is not one of {', '.join(CORRECTIONS)}")
        self._K = np.concatenate((np.asarray(self.K1, dtype=float), np.asarray(self.K2, dtype=float)))
        self._history: deque = deque(maxlen=self.delay + 1)  # X-hat over [t - tau, t], oldest first
        self._measured: np.ndarray | None = None
        self._sampled = 0  # the sample step of the last measurement
        self.error = np.zeros(2 * self.model.n)  # the last e_X

    @property
    def started(self) -> bool:
        """Whether a measurement has arrived (the prediction runs from the first)."""
        return self._measured is not None

    @property
    def x_hat(self) -> np.ndarray:
        """The current prediction X-hat(t)."""
        if not self.started:
            raise RuntimeError("the prediction starts at the first measurement")
        return self._history[-1]

    def measure(self, x_meas: np.ndarray, sampled: int) -> None:
        """A measurement X(t_k), taken at sample step ``sampled``, arrives (at t_k + tau_sc)."""
        if self._measured is None:
            x = tuple(x_meas)
            zero = (0.0,) * self.model.n
            self._history.append(np.array(x))
            for _ in range(self.delay):  # the plant has had no input yet
                x = rk4(self.model.f, 0.0, x, zero, self.dt)
                self._history.append(np.array(x))
            self._sampled = sampled
        self.error = self._history[0] - x_meas  # X-hat(t_k - tau_ca) - X(t_k)
        if self.correction == "exponential":
            gap = sampled - self._sampled  # samples since the previous measurement's, capped at tau if tau > 0
            h = (min(gap, self.delay) if self.delay else gap) * self.dt
            self._history[-1] = self._history[-1] - (1.0 - np.exp(-self._K * h)) * self.error
        self._measured, self._sampled = x_meas, sampled

    def advance(self, u: np.ndarray) -> None:
        """Let dt pass with the command u just sent."""
        pull = self._K * (self._history[0] - self._measured) if self.correction == "literal" else 0.0

        def f(t, x, v):
            return tuple(np.asarray(self.model.f(t, x, v)) - pull)

        self._history.append(np.array(rk4(f, 0.0, tuple(self.x_hat), tuple(u), self.dt)))


@dataclass
class PredictorSample:
    """One sample of ``PredictorETAC``: the state the sensor held at the sample (the last it sent;
    None before the first), J there, whether it sent, the state the command sent at this sample
    was computed from (None if none was sent), and the norm of the last prediction error."""

    x_et: np.ndarray | None
    J: float
    event: bool
    computed_from: np.ndarray | None
    prediction_error: float


@dataclass
class PredictorETAC:
    """Section 3.3's scheme with known parameters, (3.36)-(3.38), (3.59), (3.61)-(3.62), with the
    predictor or, ``predictor=False``, computing (3.59) from the delayed measurement itself;
    a ``hil.strict_feedback.loop.Scheme`` (run it with the loop's tau = tau_ca).

    Parameters
    ----------
    model : the plant's model (Theta and G known)
    trigger : the sensor's trigger (known parameters: theta_star = |Theta|)
    tau_sc, tau_ca : the sensor-to-controller and controller-to-actuator delays [s], whole samples
    dt : the sampling period [s]
    predictor : use the state predictor
    K1, K2 : the predictor's gains (diagonals) [1/s]
    correction : the predictor's correction ("exponential" or "literal")
    time_triggered : send the state at every sample (the time-triggered baseline)
    trace : when a list is given, a PredictorSample is appended to it at every sample
    """

    model: MimoModel
    trigger: SensorTrigger
    tau_sc: float = 0.0
    tau_ca: float = 0.0
    dt: float = 0.001
    predictor: bool = True
    K1: Sequence[float] = (2.0, 2.0, 2.0)
    K2: Sequence[float] = (2.0, 2.0, 2.0)
    correction: str = "exponential"
    time_triggered: bool = False
    trace: list | None = None

    def __post_init__(self) -> None:
        self._n_sc, n_ca = delay_steps(self.tau_sc, self.dt), delay_steps(self.tau_ca, self.dt)
        self._pred = StatePredictor(self.model, self.K1, self.K2, self._n_sc + n_ca, self.dt, self.correction)
        self._to_controller: deque = deque()  # (arrival step, state) on their way
        self.x_et: np.ndarray | None = None  # the last state the sensor sent (3.38)
        self.u = np.zeros(self.model.n)

    def step(self, k: int, t: float, x) -> Decision:
        x = np.asarray(x, dtype=float)
        held = self.x_et
        fire, J = self.trigger.decide(x, held, self.model.phi)
        event = fire or self.time_triggered
        if event:
            self.trigger.rule.sent()
            self.x_et = x
            self._to_controller.append((k + self._n_sc, k, x))
        computed_from = None
        while self._to_controller and self._to_controller[0][0] <= k:
            _, sampled, measured = self._to_controller.popleft()
            if self.predictor:
                self._pred.measure(measured, sampled)
            computed_from = self._pred.x_hat if self.predictor else measured
            self.u = law(computed_from, self.model.phi, self.trigger.C1, self.trigger.C2, self.model.theta,
                         self.model.G)
        if self.trace is not None:
            self.trace.append(PredictorSample(held, J, event, computed_from, float(np.linalg.norm(self._pred.error))))
        if self.predictor and self._pred.started:
            self._pred.advance(self.u)
        return Decision(tuple(self.u), event, computed_from is not None)
