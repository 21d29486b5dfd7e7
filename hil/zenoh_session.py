"""The common Zenoh options of every ``hil`` program, and the session configuration they make.

Options follow zenoh's own example programs, with the session mode renamed so that it cannot be
confused with the channel mode: ``--zenoh-mode peer|client``, ``--connect ENDPOINT``,
``--listen ENDPOINT``, ``--cfg KEY:VALUE`` (a JSON5 value), ``--zenoh-config FILE``. Multicast
scouting is off unless ``--cfg scouting/multicast/enabled:true``: explicit endpoints work
everywhere, multicast only on some LANs (docs/two-hosts.md).
"""

from __future__ import annotations

import argparse
import json

import zenoh

from hil.descriptor import ConfigError

DEFAULT_PORT = 7447


def add_arguments(parser: argparse.ArgumentParser, listen: list[str] | None = None,
                  connect: list[str] | None = None) -> None:
    """Add the Zenoh options, with the program's default endpoints."""
    g = parser.add_argument_group("zenoh")
    g.add_argument("--zenoh-mode", choices=("peer", "client"), default="peer", help="Zenoh session mode")
    g.add_argument("--connect", action="append", metavar="ENDPOINT",
                   help=f"endpoint to connect to, e.g. tcp/10.0.0.2:{DEFAULT_PORT} (default: {connect or 'none'})")
    g.add_argument("--listen", action="append", metavar="ENDPOINT",
                   help=f"endpoint to listen on (default: {listen or 'none'})")
    g.add_argument("--cfg", action="append", default=[], metavar="KEY:VALUE",
                   help="any Zenoh configuration key, with a JSON5 value, e.g. transport/link/tx/lease:1000")
    g.add_argument("--zenoh-config", metavar="FILE", help="a Zenoh configuration file")
    parser.set_defaults(_default_listen=listen or [], _default_connect=connect or [])


def config(args: argparse.Namespace) -> zenoh.Config:
    """The zenoh.Config the options describe; ConfigError names a bad value."""
    try:
        conf = zenoh.Config.from_file(args.zenoh_config) if args.zenoh_config else zenoh.Config()
    except Exception as exc:  # zenoh raises its own error type with the parser's message
        raise ConfigError(f"--zenoh-config {args.zenoh_config!r}: {exc}") from None
    listen = args.listen if args.listen is not None else args._default_listen
    connect = args.connect if args.connect is not None else args._default_connect
    settings = [("mode", json.dumps(args.zenoh_mode)), ("scouting/multicast/enabled", "false"),
                ("listen/endpoints", json.dumps(listen)), ("connect/endpoints", json.dumps(connect)),
                ("connect/timeout_ms", "2000")]
    for item in args.cfg:
        key, sep, value = item.partition(":")
        if not sep or not key:
            raise ConfigError(f"--cfg {item!r} is not of the form KEY:VALUE")
        settings.append((key, value))
    for key, value in settings:
        try:
            conf.insert_json5(key, value)
        except Exception as exc:
            raise ConfigError(f"Zenoh configuration {key}={value}: {exc}") from None
    return conf


def open_session(conf: zenoh.Config) -> zenoh.Session:
    """Open a session; a refused endpoint becomes a ConfigError naming it."""
    try:
        return zenoh.open(conf)
    except Exception as exc:
        raise ConfigError(f"cannot open the Zenoh session: {exc}") from None
