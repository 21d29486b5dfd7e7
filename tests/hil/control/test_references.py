import math

import pytest

from hil.control.references import Circle, FigureEight, Lemniscate, Line, make_reference

REFS = [Circle(0.8, 0.5, (0.2, -0.1), 0.3), Circle(1.0, -0.4), Lemniscate(1.2, 0.1), Lemniscate(2.0, 0.7, (1.0, 1.0)),
        FigureEight(1.0, 0.3), Line((1.0, 2.0), 0.7, 0.3)]


def _unwrap(a, b):
    return (b - a + math.pi) % (2 * math.pi) - math.pi


@pytest.mark.parametrize("ref", REFS, ids=lambda r: type(r).__name__)
def test_derivatives_match_finite_differences(ref):
    h = 1e-5
    for t in (0.0, 1.3, 7.7, 21.0):
        lo, mid, hi = ref.sample(t - h), ref.sample(t), ref.sample(t + h)
        dq = [(hi.q[i] - lo.q[i]) / (2 * h) for i in range(2)] + [_unwrap(lo.q[2], hi.q[2]) / (2 * h)]
        ddq = [(hi.dq[i] - lo.dq[i]) / (2 * h) for i in range(3)]
        assert mid.dq == pytest.approx(dq, abs=1e-6)
        assert mid.ddq == pytest.approx(ddq, abs=1e-6)
        assert mid.q[2] == pytest.approx(math.atan2(mid.dq[1], mid.dq[0]))


def test_lemniscate_is_5_37():
    ref, t = Lemniscate(1.2, 0.1), 4.0
    s, c = math.sin(0.4), math.cos(0.4)
    assert ref.sample(t).q[:2] == pytest.approx((1.2 * s / (1 + s * s), 1.2 * s * c / (1 + s * s)))


def test_circle_through_the_start_pose_starts_there_along_the_heading():
    pose = (0.0, 1.1, math.radians(10))
    for omega in (0.5, -0.5):
        ref = make_reference({"kind": "circle", "radius": 1.0, "omega": omega, "through_start": True}, pose)
        s = ref.sample(0.0)
        assert s.q == pytest.approx(pose)
        assert s.dq[2] == pytest.approx(omega)


def test_section_5_4_circle():
    ref = Circle(0.6, 0.5, (0.0, 0.6), -math.pi / 2)
    t = 2.0
    assert ref.sample(t).q[:2] == pytest.approx((0.6 * math.sin(1.0), -0.6 * math.cos(1.0) + 0.6))


def test_a_standing_reference_is_refused():
    with pytest.raises(ValueError, match="speed is zero"):
        Line(speed=0.0).sample(0.0)
