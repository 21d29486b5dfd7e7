"""A third process that puts bad payloads on a running pair's channel keys (used by the tests).

It listens on an endpoint that both agents connect to, learns the run id from the real traffic,
and puts, in turn, on hil/<id>/state and hil/<id>/cmd: random bytes, a wrong schema version, a map
with NaN, and a message of the wrong length, until it is terminated (SIGTERM); it then prints how many of
each it put.
"""

import argparse
import contextlib
import json
import math
import random
import signal
import threading

import msgpack
import zenoh


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--listen", required=True)
    ap.add_argument("--id", required=True)
    ap.add_argument("--period", type=float, default=0.003)
    args = ap.parse_args()
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("listen/endpoints", json.dumps([args.listen]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    rng = random.Random(1)
    run = {"id": None}
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())

    def learn(sample):
        with contextlib.suppress(Exception):
            run["id"] = msgpack.unpackb(sample.payload.to_bytes(), raw=False)["run"]

    state, cmd = f"hil/{args.id}/state", f"hil/{args.id}/cmd"
    put = {"random bytes": 0, "schema version": 0, "nan": 0, "wrong length": 0}
    with zenoh.open(conf) as session:
        subs = [session.declare_subscriber(k, learn) for k in (state, cmd)]
        while not stop.is_set():
            r = run["id"]
            bad_state = {"v": 1, "type": "state", "run": r, "seq": 10**6, "t": 0.0, "q": [0.0, 0.0, 0.0],
                         "nu": [0.0, 0.0], "cmd_seq": -1, "hold": 0.0, "cfg": 1}
            bad_cmd = {"v": 1, "type": "cmd", "run": r, "seq": 10**6, "t": 0.0, "u": [0.0, 0.0],
                       "theta_norm": 1.0, "g_norm": 1.0, "alpha1": [0.0, 0.0], "state_seq": -1, "cfg": 1}
            for key, good in ((state, bad_state), (cmd, bad_cmd)):
                vec = "q" if key == state else "u"
                session.put(key, rng.randbytes(rng.randint(1, 60)))
                session.put(key, msgpack.packb({**good, "v": 2}))
                session.put(key, msgpack.packb({**good, vec: [math.nan] * len(good[vec])}))
                session.put(key, msgpack.packb({**good, vec: good[vec][:-1]}))
            for k in put:
                put[k] += 2
            stop.wait(args.period)
        for s in subs:
            s.undeclare()
    print(json.dumps(put))


if __name__ == "__main__":
    main()
