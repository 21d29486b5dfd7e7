"""Property-based fuzzing of every decoder of outside bytes or text (strategies and checks: tests/fuzzing.py).

Each test feeds its decoder random and near-valid inputs and fails if the decoder raises anything but its
documented rejection, takes longer than TIME_LIMIT on one input, or accepts an input and gives something that
breaks an invariant (a non-finite number, a packet not in the stream, a valid input refused or misdecoded).
Derandomized, so CI sees the same inputs every run; bench/fuzz.py runs the same strategies far longer.
"""

import time

import pytest
from hypothesis import HealthCheck, given, reject, settings

from tests import fuzzing as F

TIME_LIMIT = 10.0  # [s] per input: longer is a hang
FUZZ = settings(max_examples=200, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def feed(name, case):
    """Feed one input; skip it if it hits a known fault (F.KNOWN_FAULTS, each pinned in test_known_faults)."""
    try:
        with F.time_limit(TIME_LIMIT):
            F.DECODERS[name].attempt(case)
    except Exception as exc:
        if F.fault(exc) in F.KNOWN_FAULTS:
            reject()
        raise


@FUZZ
@given(F.DECODERS["messages.decode"].inputs)
def test_message_decode_refuses_with_a_reason(case):
    feed("messages.decode", case)


@FUZZ
@given(F.DECODERS["control.unpack"].inputs)
def test_control_unpack_refuses_requests_with_a_reason(case):
    feed("control.unpack", case)


@FUZZ
@given(F.DECODERS["arcos.Receiver.feed"].inputs)
def test_arcos_receiver_yields_only_the_stream_s_valid_packets(case):
    feed("arcos.Receiver.feed", case)


@FUZZ
@given(F.DECODERS["arcos.Sip.decode"].inputs)
def test_sip_decode_raises_only_packet_error(case):
    feed("arcos.Sip.decode", case)


@FUZZ
@given(F.DECODERS["arcos.decode_config"].inputs)
def test_decode_config_reads_any_payload(case):
    feed("arcos.decode_config", case)


@FUZZ
@given(F.DECODERS["arcos.identity"].inputs)
def test_identity_reads_any_payload(case):
    feed("arcos.identity", case)


@FUZZ
@given(F.DECODERS["arcos.command_argument"].inputs)
def test_command_argument_reads_any_payload(case):
    feed("arcos.command_argument", case)


@FUZZ
@given(F.DECODERS["arcos.ArcosTwin.handle"].inputs)
def test_the_twin_survives_any_packets_after_the_handshake(case):
    feed("arcos.ArcosTwin.handle", case)


@FUZZ
@given(F.DECODERS["netem.parse"].inputs)
def test_netem_parse_raises_only_spec_error(case):
    feed("netem.parse", case)


@FUZZ
@given(F.DECODERS["scenarios.parse"].inputs)
def test_scenarios_parse_raises_only_config_error(case):
    feed("scenarios.parse", case)


class _Receiver(F.Receiver):
    """A receiver that corrupts the payloads it yields."""

    def feed(self, data, now):
        return [F.Packet(p.id, p.payload + b"!") for p in super().feed(data, now)]


def test_the_checks_catch_a_receiver_that_misdecodes(monkeypatch):
    monkeypatch.setattr(F, "Receiver", _Receiver)
    with pytest.raises(F.Violation, match="not in the stream"):
        F.attempt_stream(F.StreamCase((F.frame(0x32, b"abc"),), (0.0,), (False,), ((0x32, b"abc"),)))


def test_an_input_that_takes_too_long_is_a_hang():
    with pytest.raises(F.Hang), F.time_limit(0.05):
        time.sleep(1.0)


def test_an_undocumented_exception_is_a_crash(monkeypatch):
    def parse(text):
        raise KeyError(text)

    monkeypatch.setattr(F.netem_spec, "parse", parse)
    with pytest.raises(KeyError):
        feed("netem.parse", F.SpecCase("delay 1ms"))


BIG = "9" * 400  # an integer past float's range: TOML allows 64 bits, tomllib reads any


def _known(id, name, case, raises, reason):
    return pytest.param(name, case, id=id, marks=pytest.mark.xfail(strict=True, raises=raises, reason=reason))


def _fixed(id, name, case, raises, reason):
    """A fault the fuzzing found and the decoder no longer has (``reason`` says what it was): the input
    is now rejected as documented."""
    return pytest.param(name, case, id=id)


def _toml(text):
    return F.ScenarioCase(text=text)


# What the fuzzing found: minimal inputs of each fault; a strict xfail until the decoder is fixed, then _fixed
KNOWN = [
    _fixed("reference-kind-a-list", "scenarios.parse", _toml("[defaults]\nreference = { kind = [1] }\n[[runs]]\n"),
           TypeError, "RunDescriptor._reference (hil/protocol/descriptor.py): `kind not in REFERENCE_MODELS` on an "
           "unhashable kind raises TypeError, which pydantic passes through"),
    _fixed("plant-model-a-list", "scenarios.parse", _toml("[defaults]\nplant = { model = [1] }\n[[runs]]\n"),
           TypeError, "RunDescriptor._plant (hil/protocol/descriptor.py): `kind not in PLANT_MODELS` on a list"),
    _fixed("benchmark-plant-a-list", "scenarios.parse",
           _toml('kind = "strict-feedback"\n[defaults]\nplant = [1]\n[[runs]]\n'), TypeError,
           "BenchmarkRun._plant_defaults (hil/strict_feedback/scenario.py): `data.get('plant') not in PLANTS`"),
    _fixed("T-over-dt-overflows", "scenarios.parse", _toml("[defaults]\nT = 1e300\ndt = 1e-10\n[[runs]]\n"),
           OverflowError, "RunDescriptor._together (hil/protocol/descriptor.py): round(T / dt) of an infinite "
           "quotient"),
    _fixed("fleet-tau-over-dt-overflows", "scenarios.parse",
           _toml('kind = "consensus"\n[defaults]\ndt = 1e-10\ntau = 1e300\ngraph = { A = [[0]], B = [1] }\n'
                 "followers = [{}]\n[[runs]]\n"), OverflowError,
           "hil.control.sampling.delay_steps: round(tau / dt) of an infinite quotient (FleetKeys, BenchmarkRun)"),
    _fixed("gain-past-float", "scenarios.parse", _toml(f"[defaults]\ngains = {{ kappa1 = {BIG} }}\n[[runs]]\n"),
           OverflowError, "descriptor._number: math.isfinite of an int past float's range"),
    _fixed("heading-past-float", "scenarios.parse",
           _toml(f"[defaults]\ninitial_pose = {{ heading_deg = {BIG} }}\n[[runs]]\n"), OverflowError,
           "hil.scenarios._pose: math.radians of an int past float's range"),
    _fixed("x0-past-float", "scenarios.parse",
           _toml('kind = "strict-feedback"\n[defaults]\nplant = "manipulator"\nscheme = "tt"\nT = 1.0\ndt = 0.01\n'
                 f"x0 = [{BIG}, 0]\n[[runs]]\n"), OverflowError,
           "hil.strict_feedback.scenario._finite: math.isfinite of an int past float's range"),
    _fixed("kind-none", "scenarios.parse", F.ScenarioCase(data={"kind": None, "defaults": {}, "runs": [{}]}), KeyError,
           "hil.scenarios._header: models[None] for kind = None (data only: TOML has no null)"),
    _fixed("infinite-delay", "netem.parse", F.SpecCase("delay 1e999ms"), F.Violation,
           "netem.spec._time takes an exponent that overflows: delay = inf is accepted"),
    _fixed("infinite-rate", "netem.parse", F.SpecCase(f"rate {BIG}bit"), F.Violation,
           "netem.spec._rate takes 400 digits: rate = inf is accepted"),
    _fixed("text-of-a-long-delay", "netem.parse", F.SpecCase("delay 1000s"), F.Violation,
           "Spec.text writes 1000 s as '1e+06ms', which parse refuses (no '+' in an exponent)"),
    _fixed("text-of-a-slow-rate", "netem.parse", F.SpecCase("rate 0.4bit"), F.Violation,
           "Spec.text writes 0.4 bit/s as 'rate 0bit', which parse refuses (rate must be > 0)"),
    _fixed("text-of-a-correlation-without-jitter", "netem.parse", F.SpecCase("delay 100ms 0ms 25%"), F.Violation,
           "Spec.text writes a zero jitter's correlation without the jitter: 'delay 100ms 25%', which parse refuses"),
]


@pytest.mark.parametrize("name, case", KNOWN)
def test_known_faults(name, case):
    try:
        with F.time_limit(TIME_LIMIT):
            F.DECODERS[name].attempt(case)
    except Exception as exc:
        assert F.fault(exc) in F.KNOWN_FAULTS, f"{F.fault(exc)} is not in KNOWN_FAULTS"
        raise
