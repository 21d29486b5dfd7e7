"""A process holding a certificate (or a password) of the deployment that puts forged commands on a robot's cmd key
until it is terminated (used by the tests): well-formed, finite, with sequence numbers above any
controller's, for the run ids 0-999 in turn, once it is connected. It prints how many it put, and
to how many peers."""

import argparse
import json
import signal
import threading

import msgpack
import zenoh

from hil.transport import security


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--connect", required=True)
    ap.add_argument("--id", required=True)
    ap.add_argument("--secure")
    ap.add_argument("--auth")
    ap.add_argument("--role", required=True)
    ap.add_argument("--ready", help="a file to create once connected")
    args = ap.parse_args()
    conf = zenoh.Config()
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", "[]")
    conf.insert_json5("connect/endpoints", json.dumps([args.connect]))
    security.protect(conf, args.role, args.secure, args.auth)
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    put = 0
    with zenoh.open(conf) as session:
        while not session.info.peers_zid() and not stop.wait(0.05):
            pass  # connected to the robot agent first, or the test proves nothing
        peers = len(session.info.peers_zid())
        if args.ready and peers:
            open(args.ready, "w").close()
        while not stop.is_set():
            cmd = {"v": 1, "type": "cmd", "run": put % 1000, "seq": 10**6 + put, "t": 0.0, "u": [-0.321, 0.6458],
                   "theta_norm": 1.0, "g_norm": 1.0, "alpha1": [0.0, 0.0], "state_seq": -1, "cfg": 1}
            session.put(f"hil/{args.id}/cmd", msgpack.packb(cmd))
            put += 1
            stop.wait(0.002)
    print(json.dumps({"put": put, "peers": peers}))


if __name__ == "__main__":
    main()
