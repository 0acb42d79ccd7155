"""One place that makes Zenoh configurations: loopback only and scouting off unless the user's file says otherwise.

Defaults listen and connect on 127.0.0.1 with multicast and gossip scouting disabled
(shared/reference/zenoh.md). A user's JSON5 config file replaces the defaults; endpoints given on the
command line must then still be loopback addresses unless the file is the user's own.
"""
from __future__ import annotations

import ipaddress
import json
from pathlib import Path

from stiffmill.core.errors import InputError

__all__ = ["DEFAULT_ENDPOINT", "zenoh_config", "check_loopback", "client_config_like", "connect_endpoints"]

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"


def check_loopback(endpoint: str) -> str:
    """``endpoint`` if it names a loopback address (127.0.0.0/8, ::1, localhost), else an InputError.

    Endpoints with Zenoh metadata or configuration (``?...``, ``#...``: interfaces, bind addresses) are
    refused too; a user's own ``--config`` file can say anything.
    """
    if not isinstance(endpoint, str) or "?" in endpoint or "#" in endpoint or any(c.isspace() for c in endpoint):
        raise InputError("endpoint", endpoint, "must be a plain loopback endpoint such as tcp/127.0.0.1:7447 (no "
                                               "metadata or configuration after ? or #; give your own --config file "
                                               "for those)")
    try:
        proto, rest = endpoint.split("/", 1)
        host = rest.rsplit(":", 1)[0].strip("[]")
    except ValueError:
        raise InputError("endpoint", endpoint, "must look like tcp/127.0.0.1:7447") from None
    if proto not in ("tcp", "udp", "tls", "quic", "ws"):
        raise InputError("endpoint", endpoint, f"unknown protocol {proto!r}")
    if host != "localhost":
        try:
            if not ipaddress.ip_address(host).is_loopback:
                raise InputError("endpoint", endpoint, "is not a loopback address; give your own --config file "
                                                       "to reach other machines")
        except ValueError:
            raise InputError("endpoint", endpoint, "needs a numeric loopback address or localhost") from None
    return endpoint


def zenoh_config(mode: str = "peer", listen=(), connect=(), config_file: str | Path | None = None):
    """A zenoh.Config: the loopback-only default (multicast and gossip scouting off), or the user's file.

    ``listen``/``connect`` endpoints (loopback only) replace those of the default or of the file.
    """
    import zenoh

    listen, connect = [check_loopback(e) for e in listen], [check_loopback(e) for e in connect]
    if config_file is not None:
        try:
            cfg = zenoh.Config.from_file(str(config_file))
        except Exception as exc:  # zenoh raises its own ZError
            raise InputError("--config", str(config_file), f"is not a usable Zenoh config: {exc}") from None
        if listen:
            cfg.insert_json5("listen/endpoints", json.dumps(listen))
        if connect:
            cfg.insert_json5("connect/endpoints", json.dumps(connect))
        return cfg
    doc = {"mode": mode, "listen": {"endpoints": list(listen)}, "connect": {"endpoints": list(connect)},
           "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}}}
    return zenoh.Config.from_json5(json.dumps(doc))


def connect_endpoints(cfg) -> list[str]:
    """The endpoints a zenoh.Config connects to (a list, also when the file gives them per mode)."""
    eps = json.loads(cfg.get_json("connect/endpoints"))
    if isinstance(eps, dict):  # {router: [...], peer: [...], client: [...]}
        mode = json.loads(cfg.get_json("mode"))
        eps = eps.get(mode, [])
    return [str(e) for e in eps or []]


def client_config_like(cfg):
    """A client-mode zenoh.Config with the connect endpoints (and everything else) of ``cfg``, no listener.

    The planner service uses it to see and reach the services behind the router it connects to: peers that
    meet only at a router do not see each other with gossip scouting off (shared/reference/zenoh.md). It
    adds no endpoint: what ``cfg`` allows (loopback only, unless it is the user's own file) stays so.
    """
    import zenoh

    doc = json.loads(str(cfg))
    doc.pop("id", None)  # a second session needs its own Zenoh id
    doc["mode"] = "client"
    doc["listen"] = dict(doc.get("listen") or {}, endpoints=[])
    doc["connect"] = dict(doc.get("connect") or {}, endpoints=connect_endpoints(cfg))
    return zenoh.Config.from_json5(json.dumps(doc))
