"""What measurement noise does to each trigger form, and what the forms cost over long runs.

Run: python bench/noise_robustness.py [--plots DIR] [--seed N] [--no-long]

Prints, for the controller-side scheme (ch5-lemniscate, zeta = 0.8, 60 s) and the predictor-based
sensor-side scheme (ch5-predictor-circle, 30 s), at four levels of sensing
- ``ideal``: the exact state;
- ``quantised``: arcos sensing (SIPs every 20 ms, ARCOS's units and acceleration profile), no noise;
- ``noisy``: arcos sensing with white noise of (1 mm, 1 mm, 2 mrad, 2 mm/s, 2 mrad/s);
- ``noisy x2``: twice that,
each trigger form's channel usage (the event-triggered channel: actuator in ca, both in sc) and its
second-half max position error as a ratio to the time-triggered run's at the same level, with the
consecutive events; the fleet ch6-consensus under the noisy sensing (each follower's usage and final
error over the time-triggered run's); then (unless --no-long) the usage in every 60 s window of
ch5-lemniscate over 600 s and of ch5-predictor-circle over 300 s, noise-free (ideal) and noisy, for
the thesis's form and the dynamic one, and the torque robot's adaptation under the noise
(ch4-circle, controller-side with the uncertainty, 600 s, noisy sensing): the steps at which the projection acted
and the mean |Theta-hat|, |G-hat| over 100-200 s and over the last 100 s, without and with the
sigma-modification. --plots writes usage against noise and usage over time as PNGs. The last line
is one JSON object with every figure. Figures are from one run of the in-process simulator.
"""

from __future__ import annotations

import argparse
import json
import os

from hil import scenarios
from hil.consensus import fleet
from hil.control.metrics import usage_pct
from hil.mobile import sim

NOISE = [0.001, 0.001, 0.002, 0.002, 0.002]
LEVELS = {
    "ideal": {},
    "quantised": {"sensing": "arcos", "sip_period": 0.02},
    "noisy": {"sensing": "arcos", "sip_period": 0.02, "sensor_noise": NOISE},
    "noisy x2": {"sensing": "arcos", "sip_period": 0.02, "sensor_noise": [2 * s for s in NOISE]},
}
FORMS = ("thesis", "space", "dynamic")
SCHEMES = {"ca": ("ch5-lemniscate", 0.8, "ca", None), "sc": ("ch5-predictor-circle", None, "sc", "predictor")}
LONG = {"ca": 600.0, "sc": 300.0}
WINDOW = 60.0  # [s]


def _runs(scheme: str, level: dict, forms, seed: int, T: float | None = None) -> dict:
    """The time-triggered run and one run per form of ``scheme`` under ``level``: {name: RunResult}."""
    name, zeta, mode, compensation = SCHEMES[scheme]
    overrides = [(k, v) for k, v in level.items()] + [("seed", seed)] + ([("T", T)] if T else [])
    if compensation:
        overrides.append(("compensation", compensation))
    base = scenarios.load(name, overrides, mode=mode, zetas=[zeta] if zeta else None).runs
    tt, event = base[0], base[1]
    out = {"tt": sim.run(tt)}
    for form in forms:
        out[form] = sim.run(type(event).from_dict({**event.to_dict(), "trigger_form": form}))
    return out


def usage(result) -> float:
    """The event-triggered channel's usage [%]: the actuator's in ca, the larger channel's in sc."""
    f = result.figures
    return max(f["usage_actuator_pct"], f["usage_sensor_pct"] if f["mode"] == "sc" else 0.0)


def noise_table(seed: int) -> dict:
    out = {}
    for scheme in SCHEMES:
        for level_name, level in LEVELS.items():
            runs = _runs(scheme, level, FORMS, seed)
            tt_err = runs["tt"].figures["max_err_second_half"]
            out[f"{scheme} {level_name}"] = {
                form: {"usage_pct": usage(r), "error_ratio": r.figures["max_err_second_half"] / tt_err,
                       "events": len(r.events()), "consecutive_events": r.figures["consecutive_events"]}
                for form, r in runs.items() if form != "tt"}
    return out


def windows(result, window: float = WINDOW) -> list[float]:
    """The usage [%] of the event-triggered channel in each ``window`` of the run."""
    d = result.descriptor
    per = round(window / d.dt)
    events = result.events()
    return [usage_pct(sum(1 for k in events if i <= k < i + per), d.dt, window) for i in range(0, d.steps, per)]


def long_table(seed: int) -> dict:
    out = {}
    for scheme, T in LONG.items():
        for level_name in ("ideal", "noisy"):
            runs = _runs(scheme, LEVELS[level_name], ("thesis", "dynamic"), seed, T)
            tt_err = runs["tt"].figures["max_err_second_half"]
            out[f"{scheme} {level_name} {T:g} s"] = {
                form: {"usage_pct": usage(r), "error_ratio": r.figures["max_err_second_half"] / tt_err,
                       "consecutive_events": r.figures["consecutive_events"], "windows_pct": windows(r)}
                for form, r in runs.items() if form != "tt"}
    return out


def fleet_table(seed: int) -> dict:
    out = {}
    for form in ("thesis", "dynamic"):
        noisy = [*LEVELS["noisy"].items(), ("trigger_form", form)]
        runs = scenarios.load("ch6-consensus", [*noisy, ("seed", seed)]).runs
        figures = {r.label: fleet.simulate(r).figures for r in runs}
        tt = figures.pop("time-triggered")["agents"]
        out[form] = {label: [{"id": a["id"], "usage_pct": a["bandwidth_usage_pct"],
                              "error_ratio": a["final_error"] / b["final_error"],
                              "consecutive_events": a["consecutive_events"], "events": a["events"]}
                             for a, b in zip(f["agents"], tt)] for label, f in figures.items()}
    return out


def adaptation_table(seed: int) -> dict:
    runs = scenarios.load("ch4-circle", [("seed", seed), *LEVELS["noisy"].items(), ("T", 600.0)]).runs
    tt, base = runs[1], runs[3]  # time-triggered and controller-side, with the uncertainty
    tt_err = sim.run(tt).figures["max_err_second_half"]

    def mean(rows: list, i: int) -> float:
        return sum(r[i] for r in rows) / len(rows)

    out = {}
    for form in ("thesis", "dynamic"):
        desc = type(base).from_dict({**base.to_dict(), "trigger_form": form})
        f = sim.run(desc).figures
        early = [e for e in f["estimates"] if 100.0 <= e[0] < 200.0]
        late = [e for e in f["estimates"] if e[0] >= 500.0]
        out[form] = {"sigma_modification": f["sigma_modification"],
                     "projection_pct": 100.0 * f["projection_steps"] / desc.steps,
                     "theta_hat": [mean(early, 1), mean(late, 1)], "g_hat": [mean(early, 2), mean(late, 2)],
                     "max_err_second_half": f["max_err_second_half"],
                     "error_ratio": f["max_err_second_half"] / tt_err, "usage_pct": f["usage_actuator_pct"]}
    return out


def _print_fleet(table: dict) -> None:
    print("\nch6-consensus under the noise: each follower's usage [%] / final error over the time-triggered run's"
          " / consecutive events")
    for form, runs in table.items():
        for label, agents in runs.items():
            cells = " ".join(f"{a['usage_pct']:5.1f} % {a['error_ratio']:4.2f}x {a['consecutive_events']}/{a['events']}"
                             for a in agents)
            print(f"{form:<8} {label[:40]:<40} {cells}")


def _print_adaptation(table: dict) -> None:
    print("\nch4-circle, controller-side with the uncertainty, 600 s, noisy: projection active [% of steps],"
          " mean |Theta-hat| and |G-hat| over 100-200 s -> last 100 s")
    for form, f in table.items():
        print(f"{form:<8} sigma {f['sigma_modification']:<5g} projection {f['projection_pct']:6.2f} %  "
              f"|Theta-hat| {f['theta_hat'][0]:.3f} -> {f['theta_hat'][1]:.3f}  "
              f"|G-hat| {f['g_hat'][0]:.3f} -> {f['g_hat'][1]:.3f}  "
              f"max error (2nd half) {f['max_err_second_half']:.4f} m"
              f" = {f['error_ratio']:.2f} x the time-triggered run's, usage {f['usage_pct']:.2f} %")


def _print_noise(table: dict) -> None:
    print("usage of the event-triggered channel [%] / second-half max error over the time-triggered run's /"
          " consecutive events of events")
    print(f"{'scheme, sensing':<20}" + "".join(f"{form:>28}" for form in FORMS))
    for row, forms in table.items():
        cells = [f"{f['usage_pct']:7.2f} % {f['error_ratio']:5.2f}x {f['consecutive_events']:4d}/{f['events']:<5d}"
                 for f in forms.values()]
        print(f"{row:<20}" + "".join(f"{c:>28}" for c in cells))


def _print_long(table: dict) -> None:
    print(f"\nusage [%] per {WINDOW:g} s window, overall usage, second-half max error over the time-triggered run's")
    for row, forms in table.items():
        for form, f in forms.items():
            w = " ".join(f"{x:5.1f}" for x in f["windows_pct"])
            print(f"{row:<22} {form:<8} {w}   | {f['usage_pct']:5.2f} % {f['error_ratio']:5.2f}x "
                  f"cons {f['consecutive_events']}")


def plot(noise: dict, long: dict | None, directory: str) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    os.makedirs(directory, exist_ok=True)
    paths = []
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for ax, scheme in zip(axes, SCHEMES):
        for form in FORMS:
            ax.plot(list(LEVELS), [noise[f"{scheme} {lv}"][form]["usage_pct"] for lv in LEVELS], "o-", label=form)
        ax.set_title(f"{SCHEMES[scheme][0]} ({scheme})")
        ax.set_xlabel("sensing")
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel("channel usage [%]")
    axes[0].legend()
    fig.tight_layout()
    paths.append(os.path.join(directory, "usage_against_noise.png"))
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)
    if long:
        fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
        for ax, scheme in zip(axes, SCHEMES):
            for row, forms in long.items():
                if not row.startswith(scheme):
                    continue
                for form, f in forms.items():
                    t = [WINDOW * (i + 0.5) for i in range(len(f["windows_pct"]))]
                    ax.plot(t, f["windows_pct"], "o-", label=f"{row.split()[1]}, {form}")
            ax.set_title(f"{SCHEMES[scheme][0]} ({scheme}), per {WINDOW:g} s")
            ax.set_xlabel("t [s]")
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=8)
        axes[0].set_ylabel("channel usage [%]")
        fig.tight_layout()
        paths.append(os.path.join(directory, "usage_over_time.png"))
        fig.savefig(paths[-1], dpi=120)
        plt.close(fig)
    return paths


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plots", metavar="DIR", help="write the PNG figures into DIR")
    parser.add_argument("--seed", type=int, default=0, help="seed of the sensor noise (default 0)")
    parser.add_argument("--no-long", action="store_true", help="skip the long runs")
    args = parser.parse_args()
    noise = noise_table(args.seed)
    _print_noise(noise)
    fleets = fleet_table(args.seed)
    _print_fleet(fleets)
    long = adaptation = None
    if not args.no_long:
        long = long_table(args.seed)
        _print_long(long)
        adaptation = adaptation_table(args.seed)
        _print_adaptation(adaptation)
    if args.plots:
        for path in plot(noise, long, args.plots):
            print(f"wrote {path}")
    print(json.dumps({"noise": noise, "fleet": fleets, "long": long, "adaptation": adaptation}))


if __name__ == "__main__":
    main()
