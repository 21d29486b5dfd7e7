"""The smart sensor: the sensor-to-controller trigger, evaluated on the robot side.

It sees only what the robot side has (DESIGN.md section 3): the sample, the reference and the
gains from the channel configuration, and the controller-only quantities (|Theta-hat|, |G-hat|,
the last virtual control alpha1) and the held command from the last command message.
"""

from __future__ import annotations

from collections.abc import Sequence

from hil.control.references import RefSample
from hil.control.triggers import Estimates, StateErrorTrigger, TrackingErrorHoldTrigger
from hil.protocol.descriptor import RunDescriptor
from hil.protocol.messages import CommandMsg


class SmartSensor:
    """Decides, at each sample, whether to send it (``sc`` mode).

    ``sensor_trigger = "hold"``: tracking-error hold with (4.43) and (5.80);
    ``"literal"``: state error with (4.43)+(4.52) (torque robot) or (5.74)+(5.80) (velocity robot);
    either in the run's trigger form (``trigger_form``, ``trigger_margin``), whose automatic margin
    comes from the noise of the samples this sensor itself takes.
    """

    def __init__(self, desc: RunDescriptor):
        args = (desc.zeta, tuple(desc.gain("c1")), tuple(desc.gain("c2")), desc.gain("lipschitz"), desc.trigger())
        self.trigger: TrackingErrorHoldTrigger | StateErrorTrigger
        if desc.sensor_trigger == "hold":
            self.trigger = TrackingErrorHoldTrigger(*args)
        else:
            torque = desc.plant["model"] == "torque"
            self.trigger = StateErrorTrigger(*args, torque=torque, phi=desc.model(nominal=True).phi)

    def should_send(self, ref: RefSample, q: Sequence[float], nu: Sequence[float], held: CommandMsg | None,
                    resend: bool = False) -> bool:
        """True if the sample (q, nu), taken when the reference was ``ref``, is an event; ``resend``
        makes it one (the last event went unanswered) and holds its error variables as a new event's."""
        if resend:
            self.trigger.reset()
        est = Estimates(held.theta_norm, held.g_norm, held.alpha1) if held else Estimates()
        u = held.u if held else (0.0, 0.0)
        return self.trigger.fires(q, nu, ref, est, u)
