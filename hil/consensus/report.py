"""Tables of fleet runs, in the layout of Tables 6.1 and 6.2, with the thesis's figures beside ours."""

from __future__ import annotations

from typing import TYPE_CHECKING

from hil.tables import cell, grid

if TYPE_CHECKING:
    from hil.scenarios import Scenario

# (our key, the thesis's column label)
COLUMNS = [("events", "Number of Events"), ("bandwidth_usage_pct", "Bandwidth Usage (%)"),
           ("iet_mean", "Inter-event Times (s): Average"), ("iet_max", "Maximum")]
OURS = [("final_error", "final error [m]"), ("max_err_second_half", "max error, second half [m]"),
        ("j_positive_steps", "J > 0 whatever e"), ("clamped_commands", "clamped")]


def table(fleet: Scenario, figures: list[dict]) -> str:
    """One block per run: a row per follower (the thesis's under it where it has one), then the
    links' transmissions and drops."""
    parts = [f"{fleet.name}: {fleet.title}", f"({fleet.source})" if fleet.source else ""]
    for fig, thesis in zip(figures, fleet.thesis):
        head = [["agent", "leader", *(k for k, _ in COLUMNS), *(k for k, _ in OURS)],
                ["", "", *(f"T{fleet.table}: {label}" for _, label in COLUMNS), *(label for _, label in OURS)]]
        rows = []
        for i, a in enumerate(fig["agents"]):
            rows.append([f"Agent {i + 1} ({a['id']})", "yes" if a["leader_linked"] else "no",
                         *(cell(a[k]) for k, _ in COLUMNS), *(cell(a[k]) for k, _ in OURS)])
            if thesis:
                rows.append(["  thesis", "", *(cell(thesis["agents"][i].get(k)) for k, _ in COLUMNS),
                             *("" for _ in OURS)])
        zeta = "" if fig["zeta"] is None else f", zeta {fig['zeta']:g}"
        ended = f"; diverged at {fig['diverged_at_s']:.2f} s" if fig["diverged"] else ""
        parts += ["", f"{fig['label']} ({fig['mode']}{zeta}, compensation {fig['compensation']}, "
                      f"tau {fig['tau']:g} s{', netem ' + repr(fig['netem']) if fig['netem'] else ''}{ended})",
                  grid(head, rows), _links(fig["links"])]
    note = ("Bandwidth usage (6.28): events x dt / T x 100. Errors are distances from the follower's place:"
            " the leader's position, minus its displacement in a formation. Links carry every agent's state"
            " every dt; their transmissions are counted at the sender, before netem.")
    return "\n".join([*parts, "", note])


def _links(links: list[dict]) -> str:
    sent = sum(link["transmissions"] for link in links)
    dropped = [f"{link['from']}->{link['to']} {link['dropped']}" for link in links if link["dropped"]]
    # (malformed messages, over Zenoh, are in the JSON's dropped_messages)
    return (f"links: {len(links)}, {sent} transmissions, "
            + (f"dropped: {', '.join(dropped)}" if dropped else "none dropped"))
