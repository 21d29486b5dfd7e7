import pytest

from netem.spec import Spec, SpecError, parse


def test_a_full_spec_as_netem_writes_it():
    s = parse("delay 100ms 10ms 25% distribution normal loss gemodel 1% 10% duplicate 5% seed 7")
    assert (s.delay, s.jitter, s.delay_corr, s.distribution) == pytest.approx((0.1, 0.01, 0.25, "normal"))
    assert s.loss == pytest.approx(("gemodel", 0.01, 0.10, 1.0, 0.0))  # 1-h and 1-k default to 1 and 0
    assert s.duplicate == pytest.approx(0.05) and s.seed == 7 and s.limit == 1000


def test_netem_defaults():
    assert parse("loss state 2%").loss == pytest.approx(("state", 0.02, 0.98, 0.0, 1.0, 0.0))
    assert parse("loss gemodel 3%").loss == pytest.approx(("gemodel", 0.03, 0.97, 1.0, 0.0))
    assert parse("loss 10%").loss == parse("loss random 10%").loss == pytest.approx(("random", 0.1, 0.0))
    assert parse("delay 10ms reorder 25%").gap == 1
    assert parse("rate 1mbit 20 53 5") == Spec(rate=1e6, packet_overhead=20, cell_size=53, cell_overhead=5)
    assert parse("rate 10kbps").rate == 80e3 and parse("delay 1s").delay == 1.0 and parse("delay 500us").delay == 5e-4
    assert parse("") == Spec()


@pytest.mark.parametrize("text", ["delay 100ms 10ms 25% distribution normal loss gemodel 1% 10%",
                                  "delay 10ms reorder 100% gap 5 duplicate 1%",
                                  "rate 1mbit 14 limit 10 seed 3 inorder"])
def test_text_round_trips(text):
    assert parse(parse(text).text()) == parse(text)


@pytest.mark.parametrize("text, word", [
    ("delay -5ms", "'-5ms'"),
    ("loss 120%", "'120%'"),
    ("delay 10 ms", "'10'"),
    ("loss ten", "'ten'"),
    ("delay 10ms jitter 5ms", "'jitter'"),
    ("duplicate 5", "'5'"),
    ("gap 5", "'gap'"),
    ("loss state 1% 2% 3% 4% 5% 6%", "'6%'"),
    ("rate fast", "'fast'"),
    ("limit 0", "'0'"),
])
def test_bad_words_are_named(text, word):
    with pytest.raises(SpecError) as exc:
        parse(text, "netem_ca")
    assert word in str(exc.value) and "netem_ca" in str(exc.value)


def test_inconsistent_specs_are_refused():
    with pytest.raises(SpecError, match="'gap' needs a reorder probability"):
        parse("delay 10ms reorder 0% gap 5")
    with pytest.raises(SpecError, match="p13 \\+ p14 and p31 \\+ p32 must each be at most 100%"):
        parse("loss state 80% 50% 60% 50% 80%")
    with pytest.raises(SpecError, match="'loss' needs a PERCENT"):
        parse("delay 10ms loss")


def test_reorder_and_distribution_need_a_delay():
    with pytest.raises(SpecError, match="'reorder' needs a delay"):
        parse("reorder 5%")
    with pytest.raises(SpecError, match="'distribution' needs both a delay and a jitter"):
        parse("delay 10ms distribution normal")
