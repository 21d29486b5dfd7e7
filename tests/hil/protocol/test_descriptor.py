"""The run descriptor (hil.protocol.descriptor): what every run key accepts, what it refuses and
how, and the live changes of its channel fields."""

import math

import pytest

from hil.errors import ConfigError
from hil.protocol.descriptor import CHANNEL_FIELDS, RunDescriptor


def _refusal(**data):
    with pytest.raises(ConfigError) as exc:
        RunDescriptor.from_dict(data)
    return str(exc.value)


def test_the_plain_data_goes_over_the_wire_and_comes_back_equal():
    desc = RunDescriptor.from_dict({"mode": "ca", "zeta": 0.6, "netem_ca": "delay 10ms", "initial_pose": [1, 2, 0.5],
                                    "reference": {"kind": "lemniscate", "a": 1.0}})
    data = desc.to_dict()
    assert data["initial_pose"] == [1, 2, 0.5] and isinstance(data["sensor_noise"], list)
    assert RunDescriptor.from_dict(data) == desc
    assert desc.steps == round(desc.T / desc.dt) == 1500


@pytest.mark.parametrize("data, message", [
    ({"zetta": 0.5}, "unknown run key 'zetta' (did you mean 'zeta'?)"),
    ({"mode": "cc"}, "mode='cc' is not one of tt, ca, sc"),
    ({"dt": 0}, "dt=0 must be > 0"),
    ({"T": float("nan")}, "T must be a finite number, got nan"),
    ({"adaptation": "yes"}, "adaptation must be true or false, got 'yes'"),
    ({"seed": 1.5}, "seed must be an integer, got 1.5"),
    ({"sensor_noise": [0.0, 0.0]}, "sensor_noise must be a list of 5 numbers, got [0.0, 0.0]"),
    ({"sensor_noise": [0.0, -1.0, 0.0, 0.0, 0.0]}, "sensor_noise[1]=-1.0 must be >= 0"),
    ({"sip_period": 0.0105}, "sip_period=0.0105 must be a whole number of milliseconds from 1 to 255"),
    ({"trigger_margin": "big"}, 'trigger_margin must be "auto" or a number, got \'big\''),
    ({"plant": {"model": "torque", "mass": 3}}, "plant.mass"),
    ({"reference": {"kind": "circle", "omega": 0}}, "reference.omega=0 gives a standing reference"),
    ({"netem_sc": "delay banana"}, "banana"),
    ({"delay_sc": 0.1, "netem_sc": "delay 20ms"}, "delay_sc=0.1 and netem_sc both set a delay: give it once"),
])
def test_a_bad_value_is_refused_naming_the_key_and_the_value(data, message):
    assert message in _refusal(**data)


def test_a_change_is_the_next_version_of_the_channel_fields_only():
    desc = RunDescriptor.from_dict({"mode": "ca", "delay_ca": 0.1})
    new = desc.changed({"zeta": 0.5, "netem_ca": "delay 100ms 10ms loss 5%"})
    assert (new.version, new.zeta, new.delay_ca, new.netem_ca) == (2, 0.5, 0.0, "delay 100ms 10ms loss 5%")
    assert new.changed({"mode": "sc"}).version == 3
    assert {k for k in RunDescriptor.model_fields if getattr(new, k) != getattr(desc, k)} <= {*CHANNEL_FIELDS,
                                                                                               "version"}
    with pytest.raises(ConfigError, match="'T' cannot change during a run"):
        desc.changed({"T": 10.0})
    with pytest.raises(ConfigError, match="zeta=1.5"):
        desc.changed({"zeta": 1.5})


def test_each_version_and_direction_draws_its_own_netem_stream():
    desc = RunDescriptor.from_dict({"netem_sc": "loss 50%", "netem_ca": "loss 50%", "seed": 4})

    def drops(channel):
        for i in range(200):
            channel.offer(i, 0.0)
        return channel.stats()["dropped"]["loss"]

    first = drops(desc.channel("sc"))
    assert first == drops(desc.channel("sc"))  # a seed gives the same stream
    assert len({first, drops(desc.channel("ca")), drops(desc.changed({"zeta": 0.5}).channel("sc"))}) > 1


def test_replaced_validates_what_it_replaces():
    desc = RunDescriptor.from_dict({})
    assert desc.replaced(T=10.0).steps == 500
    with pytest.raises(ConfigError, match="T=-1.0 must be > 0"):
        desc.replaced(T=-1.0)


def test_the_trigger_form_and_the_dynamic_condition():
    form = RunDescriptor.from_dict({"trigger_form": "dynamic", "trigger_margin": 0.01}).trigger()
    assert (form.name, form.margin, form.dt) == ("dynamic", 0.01, 0.02)
    message = _refusal(trigger_form="dynamic", dt=0.2, dynamic_theta=0.1)
    assert "dt (rate + 1/theta) must be at most 1" in message
    assert math.isclose(RunDescriptor.from_dict({}).model().limits()[1], math.radians(150.0))
