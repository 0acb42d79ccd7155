"""The loopback guard of plugin/zconfig.py: every session it makes stays on 127.0.0.1 with scouting off."""
from __future__ import annotations

import os
import re
import socket

import pytest

from stiffmill.core.errors import InputError
from stiffmill.plugin.zconfig import check_loopback, zenoh_config

NOT_LOOPBACK = ["tcp/0.0.0.0:7447", "tcp/[::]:7447", "tcp/10.1.2.3:7447", "tcp/192.168.0.7:7447",
                "udp/224.0.0.224:7446", "tcp/example.com:7447", "tcp/localhost.example.com:7447",
                "tcp/127.0.0.1.example.com:7447", "tcp/[::ffff:10.0.0.1]:7447",
                "tcp/127.0.0.1:7447#iface=eth0", "tcp/127.0.0.1:7447?bind=0.0.0.0:0", "tcp/10.0.0.1", "7447",
                "tcp/ 127.0.0.1:7447", "serial//dev/ttyS0"]


@pytest.mark.parametrize("endpoint", NOT_LOOPBACK)
def test_non_loopback_endpoints_are_refused(endpoint, tmp_path):
    with pytest.raises(InputError):
        check_loopback(endpoint)
    for kw in ({"listen": [endpoint]}, {"connect": [endpoint]}):
        with pytest.raises(InputError):
            zenoh_config("peer", **kw)
    own = tmp_path / "own.json5"  # the user's own file may say anything, but not the command line beside it
    own.write_text('{ mode: "peer", scouting: { multicast: { enabled: false } } }')
    with pytest.raises(InputError):
        zenoh_config("peer", connect=[endpoint], config_file=own)


@pytest.mark.parametrize("endpoint", ["tcp/127.0.0.1:7447", "tcp/127.0.0.2:1", "tcp/[::1]:7447",
                                      "tcp/localhost:7447", "udp/127.0.0.1:7447"])
def test_loopback_endpoints_are_accepted(endpoint):
    assert check_loopback(endpoint) == endpoint
    cfg = zenoh_config("client", [], [endpoint])
    assert endpoint in cfg.get_json("connect/endpoints")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _my_sockets() -> dict:
    """inode -> (protocol, local address) of the sockets this process holds."""
    inodes = set()
    for fd in os.listdir("/proc/self/fd"):
        try:
            m = re.match(r"socket:\[(\d+)\]", os.readlink(f"/proc/self/fd/{fd}"))
        except OSError:
            continue
        if m:
            inodes.add(m.group(1))
    out = {}
    for proto in ("tcp", "tcp6", "udp", "udp6"):
        for line in open(f"/proc/net/{proto}").read().splitlines()[1:]:
            f = line.split()
            if f[9] in inodes:
                out[f[9]] = (proto, f[1].rsplit(":", 1)[0])
    return out


LOOPBACK_HEX = {"0100007F", "00000000000000000000000001000000"}  # 127.0.0.1, ::1 as /proc/net shows them


def test_a_default_session_has_loopback_tcp_only_and_no_udp():
    import zenoh

    cfg = zenoh_config("peer", [f"tcp/127.0.0.1:{_free_port()}"])
    assert cfg.get_json("scouting/multicast/enabled") == "false"
    assert cfg.get_json("scouting/gossip/enabled") == "false"
    before = set(_my_sockets())
    with zenoh.open(cfg):
        new = {k: v for k, v in _my_sockets().items() if k not in before}
    assert new, "the session opened no listener"
    assert all(proto.startswith("tcp") for proto, _ in new.values()), new  # no UDP: no multicast scouting
    assert all(addr in LOOPBACK_HEX for _, addr in new.values()), new


def test_the_services_second_session_keeps_the_loopback_config():
    """The client session a service opens to reach services behind its router adds no endpoint."""
    import json

    from stiffmill.plugin.zconfig import client_config_like

    peer = zenoh_config("peer", ["tcp/127.0.0.1:7447"], ["tcp/127.0.0.1:7448"])
    c = client_config_like(peer)
    assert json.loads(c.get_json("mode")) == "client"
    assert json.loads(c.get_json("listen/endpoints")) == []
    assert json.loads(c.get_json("connect/endpoints")) == ["tcp/127.0.0.1:7448"]
    assert c.get_json("scouting/multicast/enabled") == "false" and c.get_json("scouting/gossip/enabled") == "false"
