"""The smart sensor (robot_agent.smart_sensor): the robot-side trigger of ``sc`` runs."""

from hil.control.references import make_reference
from hil.control.triggers import StateErrorTrigger, TrackingErrorHoldTrigger
from hil.protocol.descriptor import RunDescriptor
from hil.protocol.messages import CommandMsg
from robot_agent.smart_sensor import SmartSensor

HELD = CommandMsg(0, 0.0, (0.1, 0.0), 1.0, 1.0)


def _sensor(**keys):
    desc = RunDescriptor.from_dict({"mode": "sc", "zeta": 0.6, **keys})
    return SmartSensor(desc), make_reference(desc.reference, desc.initial_pose)


def test_the_first_sample_is_sent_an_unchanged_one_is_not_and_an_unanswered_event_is_sent_again():
    sensor, ref = _sensor()
    r = ref.sample(0.0)
    assert sensor.should_send(r, (0.0, 0.0, 0.0), (0.0, 0.0), None)
    assert not sensor.should_send(r, (0.0, 0.0, 0.0), (0.0, 0.0), None)
    assert sensor.should_send(r, (0.0, 0.0, 0.0), (0.0, 0.0), None, resend=True)


def test_the_run_chooses_the_sensor_s_trigger():
    assert isinstance(_sensor()[0].trigger, TrackingErrorHoldTrigger)
    assert isinstance(_sensor(sensor_trigger="literal")[0].trigger, StateErrorTrigger)


def test_a_margin_holds_back_what_the_printed_trigger_would_send():
    def sent(margin):
        sensor, ref = _sensor(trigger_form="space", trigger_margin=margin)
        return [sensor.should_send(ref.sample(k * 0.02), (0.3 * k, 0.0, 0.0), (0.0, 0.0), HELD if k else None)
                for k in range(6)]

    printed, held_back = sent(0.0), sent(10.0)
    assert printed[0] and held_back[0]
    assert sum(printed) > 1 and sum(held_back) == 1
