"""A channel direction's impairments, written as tc-netem writes them, and their parser.

    delay 100ms 10ms 25% distribution normal loss gemodel 1% 10% duplicate 1% seed 7

Words and defaults follow tc-netem (docs/netem.md): ``delay TIME [JITTER [CORRELATION]]``,
``distribution uniform|normal|pareto|paretonormal`` (needs delay and jitter), ``loss [random]
PERCENT [CORRELATION]``, ``loss state P13 [P31 [P32 [P23 [P14]]]]``, ``loss gemodel P [R [1-H
[1-K]]]``, ``duplicate PERCENT [CORRELATION]``, ``reorder PERCENT [CORRELATION] [gap N]`` (needs
a delay), ``rate RATE [PACKETOVERHEAD [CELLSIZE [CELLOVERHEAD]]]``, ``limit PACKETS`` (1000),
``seed N``, and ``inorder`` (ours: keep arrival order under jitter, as a child pfifo does).
Times take a unit (s, ms, us); probabilities and correlations end in %.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass


class SpecError(ValueError):
    """A netem spec that cannot be parsed; the message names the offending word."""

_TIME = {"s": 1.0, "sec": 1.0, "secs": 1.0, "ms": 1e-3, "msec": 1e-3, "msecs": 1e-3,
         "us": 1e-6, "usec": 1e-6, "usecs": 1e-6}
_RATE = {"bit": 1.0, "kbit": 1e3, "mbit": 1e6, "gbit": 1e9,
         "bps": 8.0, "kbps": 8e3, "mbps": 8e6, "gbps": 8e9}
DISTRIBUTIONS = ("uniform", "normal", "pareto", "paretonormal")


@dataclass(frozen=True)
class Spec:
    """Parsed impairments of one direction; times in s, probabilities in [0, 1], rate in bit/s."""

    delay: float = 0.0
    jitter: float = 0.0
    delay_corr: float = 0.0
    distribution: str = "uniform"
    loss: tuple = ()  # ("random", p, corr) | ("state", p13, p31, p32, p23, p14) | ("gemodel", p, r, 1-h, 1-k)
    duplicate: float = 0.0
    duplicate_corr: float = 0.0
    reorder: float = 0.0
    reorder_corr: float = 0.0
    gap: int = 0
    rate: float = 0.0
    packet_overhead: int = 0
    cell_size: int = 0
    cell_overhead: int = 0
    limit: int = 1000
    seed: int | None = None
    inorder: bool = False

    def text(self) -> str:
        """The spec written back in netem's words (a canonical form; empty for no impairment)."""
        out = []
        if self.delay or self.jitter:
            out += ["delay", _ms(self.delay)] + ([_ms(self.jitter)] if self.jitter else [])
            out += [_pct(self.delay_corr)] if self.delay_corr and self.jitter else []  # of no jitter: no effect
            out += ["distribution", self.distribution] if self.distribution != "uniform" else []
        if self.loss:
            out += ["loss", self.loss[0]] + [_pct(p) for p in self.loss[1:]]
        if self.duplicate:
            out += ["duplicate", _pct(self.duplicate)] + ([_pct(self.duplicate_corr)] if self.duplicate_corr else [])
        if self.reorder:
            out += ["reorder", _pct(self.reorder)] + ([_pct(self.reorder_corr)] if self.reorder_corr else [])
            out += ["gap", str(self.gap)]
        if self.rate:
            out += ["rate", f"{_plain(self.rate)}bit"]
            extra = [self.packet_overhead, self.cell_size, self.cell_overhead]
            while extra and not extra[-1]:
                extra.pop()
            out += [str(x) for x in extra]
        if self.limit != 1000:
            out += ["limit", str(self.limit)]
        if self.seed is not None:
            out += ["seed", str(self.seed)]
        if self.inorder:
            out += ["inorder"]
        return " ".join(out)


def _ms(t: float) -> str:
    return f"{_plain(t * 1e3)}ms"


def _pct(p: float) -> str:
    return f"{_plain(p * 100)}%"


def _plain(x: float) -> str:
    """``x`` in positional notation (parse takes no exponent sign), at most 6 significant digits
    after any integer part: 1e6 -> '1000000', 0.4 -> '0.4', 1.25e-7 -> '0.000000125'."""
    text = f"{x:.6g}"
    if "e" not in text:
        return text
    digits = max(0, 5 - math.floor(math.log10(abs(x))))
    return f"{x:.{digits}f}".rstrip("0").rstrip(".") if digits else f"{x:.0f}"


class _Words:
    def __init__(self, text: str, where: str):
        self.words = text.split()
        self.i = 0
        self.where = where

    def error(self, message: str, word: str | None = None) -> SpecError:
        word = word if word is not None else (self.words[self.i - 1] if self.i else "")
        return SpecError(f"{self.where}: {message} at {word!r} (word {self.i}) in {' '.join(self.words)!r}")

    def peek(self) -> str | None:
        return self.words[self.i] if self.i < len(self.words) else None

    def take(self, needs: str = "") -> str:
        if self.i >= len(self.words):
            after = self.words[-1] if self.words else ""
            raise SpecError(f"{self.where}: {after!r} needs {needs or 'a value'}, and {' '.join(self.words)!r}"
                            f" ends there")
        self.i += 1
        return self.words[self.i - 1]

    def optional(self, parse) -> float | None:
        """The next word parsed by ``parse`` if it is one, else None (the word is left)."""
        word = self.peek()
        if word is None:
            return None
        try:
            value = parse(word)
        except ValueError:
            return None
        self.i += 1
        return value


def _time(word: str) -> float:
    m = re.fullmatch(r"([0-9]*\.?[0-9]+(?:e-?[0-9]+)?)([a-z]+)", word)
    if not m or m.group(2) not in _TIME:
        raise ValueError(word)
    return _finite(float(m.group(1)) * _TIME[m.group(2)], word)


def _percent(word: str) -> float:
    m = re.fullmatch(r"(-?[0-9]*\.?[0-9]+(?:e-?[0-9]+)?)%", word)
    if not m:
        raise ValueError(word)
    return float(m.group(1)) / 100.0


def _rate(word: str) -> float:
    m = re.fullmatch(r"([0-9]*\.?[0-9]+)([a-z]+)", word.lower())
    if not m or m.group(2) not in _RATE:
        raise ValueError(word)
    return _finite(float(m.group(1)) * _RATE[m.group(2)], word)


def _finite(value: float, word: str) -> float:
    if not math.isfinite(value):
        raise ValueError(word)
    return value


def _integer(word: str) -> int:
    if not re.fullmatch(r"-?[0-9]+", word):
        raise ValueError(word)
    return int(word)


def _probability(w: _Words, word: str, what: str) -> float:
    try:
        p = _percent(word)
    except ValueError:
        raise w.error(f"{what} must be a percentage such as 10%", word) from None
    if not 0.0 <= p <= 1.0:
        raise w.error(f"{what} must be between 0% and 100%", word)
    return p


def parse(text: str, where: str = "netem") -> Spec:
    """Parse a netem spec; SpecError names the offending word."""
    w = _Words(text or "", where)
    kw: dict = {}
    while (word := w.peek()) is not None:
        w.take()
        if word == "delay":
            kw.update(_delay(w))
        elif word == "distribution":
            name = w.take("a distribution name")
            if name not in DISTRIBUTIONS:
                raise w.error(f"unknown distribution (one of {', '.join(DISTRIBUTIONS)})", name)
            kw["distribution"] = name
        elif word == "loss":
            kw["loss"] = _loss(w)
        elif word in ("duplicate", "reorder"):
            kw[word] = _probability(w, w.take("a PERCENT"), word)
            corr = w.optional(_percent)
            if corr is not None:
                kw[f"{word}_corr"] = _probability(w, w.words[w.i - 1], f"{word} correlation")
            if word == "reorder" and w.peek() == "gap":
                w.take()
                kw["gap"] = _positive_int(w, "gap")
        elif word == "gap":
            raise w.error("gap without reorder")
        elif word == "rate":
            kw.update(_rate_words(w))
        elif word == "limit":
            kw["limit"] = _positive_int(w, "limit")
        elif word == "seed":
            try:
                kw["seed"] = _integer(w.take("an integer"))
            except ValueError:
                raise w.error("seed must be an integer") from None
        elif word == "inorder":
            kw["inorder"] = True
        else:
            raise w.error("unknown word (delay, distribution, loss, duplicate, reorder, rate, limit, seed, inorder)",
                          word)
    spec = Spec(**kw)
    if spec.distribution != "uniform" and not (spec.delay and spec.jitter):
        raise SpecError(f"{where}: 'distribution' needs both a delay and a jitter in {text!r}")
    if spec.reorder and not spec.delay:
        raise SpecError(f"{where}: 'reorder' needs a delay (reordering is not possible without one) in {text!r}")
    if spec.gap and not spec.reorder:
        raise SpecError(f"{where}: 'gap' needs a reorder probability above 0% in {text!r}")
    if spec.reorder and not spec.gap:
        spec = Spec(**{**kw, "gap": 1})
    if spec.loss and spec.loss[0] == "state":
        _, p13, p31, p32, _p23, p14 = spec.loss
        if p13 + p14 > 1.0 or p31 + p32 > 1.0:
            raise SpecError(f"{where}: loss state: p13 + p14 and p31 + p32 must each be at most 100% in {text!r}")
    return spec


def _delay(w: _Words) -> dict:
    word = w.take("a TIME")
    if word.startswith("-"):
        raise w.error("delay must be >= 0", word)
    try:
        delay = _time(word)
    except ValueError:
        raise w.error("delay must be a time with a unit, such as 100ms", word) from None
    out = {"delay": delay}
    jitter = w.optional(_time)
    if jitter is not None:
        out["jitter"] = jitter
        corr = w.optional(_percent)
        if corr is not None:
            out["delay_corr"] = _probability(w, w.words[w.i - 1], "delay correlation")
    elif (nxt := w.peek()) is not None and nxt.startswith("-"):
        w.take()
        raise w.error("jitter must be >= 0", nxt)
    return out


def _loss(w: _Words) -> tuple:
    kind = w.peek()
    if kind in ("state", "gemodel"):
        w.take()
        first = _probability(w, w.take("a PERCENT"), f"loss {kind} probability")
        rest = []
        while (p := w.optional(_percent)) is not None:
            rest.append(_probability(w, w.words[w.i - 1], f"loss {kind} probability"))
        if kind == "state":
            if len(rest) > 4:
                raise w.error("loss state takes at most 5 probabilities")
            defaults = [1.0 - first, 0.0, 1.0, 0.0]  # p31, p32, p23, p14 (iproute2)
            return ("state", first, *(rest + defaults[len(rest):]))
        if len(rest) > 3:
            raise w.error("loss gemodel takes at most 4 probabilities")
        defaults = [1.0 - first, 1.0, 0.0]  # r, 1-h, 1-k
        return ("gemodel", first, *(rest + defaults[len(rest):]))
    if kind == "random":
        w.take()
    p = _probability(w, w.take("a PERCENT"), "loss")
    corr = w.optional(_percent)
    return ("random", p, 0.0 if corr is None else _probability(w, w.words[w.i - 1], "loss correlation"))


def _rate_words(w: _Words) -> dict:
    word = w.take("a RATE")
    try:
        rate = _rate(word)
    except ValueError:
        raise w.error("rate must be a rate with a unit, such as 1mbit or 100kbps", word) from None
    if rate <= 0:
        raise w.error("rate must be > 0", word)
    out = {"rate": rate}
    for name in ("packet_overhead", "cell_size", "cell_overhead"):
        value = w.optional(_integer)
        if value is None:
            break
        if name == "cell_size" and value < 0:
            raise w.error("cell size must be >= 0")
        out[name] = value
    return out


def _positive_int(w: _Words, what: str) -> int:
    word = w.take("a whole number")
    try:
        value = _integer(word)
    except ValueError:
        raise w.error(f"{what} must be a whole number", word) from None
    if value < 1:
        raise w.error(f"{what} must be at least 1", word)
    return value
