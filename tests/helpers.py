"""Shared test helpers (not fixtures)."""

from __future__ import annotations

import ipaddress
import os
import socket
import time
from collections.abc import Iterator

import numpy as np
import pinocchio as pin
import pytest

import synergy_pin as sp


def smooth_trajectory(robot: sp.Robot, K: int, N: int, T: float, seed: int, amp: float = 0.3):
    """Random smooth joint trajectories with analytic derivatives: (K, N+1, nv) each."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, T, N + 1)
    nv = robot.nv
    n_modes = 3
    c = rng.uniform(-amp, amp, (K, n_modes, nv))
    w = rng.uniform(0.5, 3.0, (K, n_modes, nv)) * 2 * np.pi / T
    ph = rng.uniform(0, 2 * np.pi, (K, n_modes, nv))
    arg = w[:, :, None, :] * t[None, None, :, None] + ph[:, :, None, :]
    q = robot.q0 + np.sum(c[:, :, None, :] * (np.sin(arg) - np.sin(ph)[:, :, None, :]), axis=1)
    v = np.sum(c[:, :, None, :] * w[:, :, None, :] * np.cos(arg), axis=1)
    a = -np.sum(c[:, :, None, :] * w[:, :, None, :] ** 2 * np.sin(arg), axis=1)
    return t, q, v, a


# ------------------------------------------------- processes and sockets (Linux /proc)
def has_proc_net() -> bool:
    """Whether this system exposes processes and TCP sockets under /proc (Linux)."""
    return os.path.isfile("/proc/net/tcp") and os.path.isdir(f"/proc/{os.getpid()}/fd")


def _decode_address(hexaddr: str) -> str:
    """/proc/net/tcp{,6} addresses are 32-bit words in host (little-endian) order."""
    raw = bytes.fromhex(hexaddr)
    words = b"".join(raw[i:i + 4][::-1] for i in range(0, len(raw), 4))
    return socket.inet_ntop(socket.AF_INET if len(raw) == 4 else socket.AF_INET6, words)


def _listening(inodes: set[str] | None = None) -> list[tuple[str, int]]:
    out = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        if not os.path.isfile(table):
            continue
        with open(table) as f:
            next(f)
            for row in f:
                cols = row.split()
                if cols[3] != "0A":  # TCP_LISTEN
                    continue
                if inodes is not None and cols[9] not in inodes:
                    continue
                addr, port = cols[1].split(":")
                out.append((_decode_address(addr), int(port, 16)))
    return out


def listening_ports() -> set[int]:
    """Every TCP port something on this machine (network namespace) listens on."""
    return {port for _, port in _listening()}


#: Mark for tests that start a live replay server: under pytest-xdist (``--dist loadgroup``) they run on one worker,
#: one after another. port_closed() looks at the whole machine, and meshcat counts up from port 7000, so another
#: worker's server could take a port a test has just freed and is checking.
live_server = pytest.mark.xdist_group("live-server")


def port_closed(port: int, within: float = 5.0) -> bool:
    """Whether nothing listens on ``port`` now or within ``within`` seconds (sockets close after their process)."""
    deadline = time.monotonic() + within
    while port in listening_ports():
        if time.monotonic() >= deadline:
            return False
        time.sleep(0.05)
    return True


def listening_sockets(pid: int) -> list[tuple[str, int]]:
    """(address, port) of the TCP sockets process ``pid`` listens on."""
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[len("socket:["):-1])
    return _listening(inodes)


def _stat(pid: int) -> tuple[str, int] | None:
    """(state, parent pid) of a process, None if it does not exist."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            text = f.read()
    except OSError:
        return None
    fields = text[text.rindex(")") + 2:].split()  # the command name may hold spaces and parentheses
    return fields[0], int(fields[1])


def children(pid: int) -> set[int]:
    """Live (not zombie) child processes of ``pid``."""
    out = set()
    for name in os.listdir("/proc"):
        if name.isdigit():
            st = _stat(int(name))
            if st is not None and st[1] == pid and st[0] != "Z":
                out.add(int(name))
    return out


def gone(pid: int, within: float = 0.0) -> bool:
    """Whether process ``pid`` has exited (or is a zombie) now or within ``within`` seconds."""
    deadline = time.monotonic() + within
    while True:
        st = _stat(pid)
        if st is None or st[0] == "Z":
            return True
        if time.monotonic() >= deadline:
            return False
        time.sleep(0.05)


def outward_address() -> str | None:
    """A non-loopback IPv4 address of this machine, if it has one."""
    candidates = []
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.connect(("192.0.2.1", 9))  # UDP: picks the route, sends nothing
            candidates.append(s.getsockname()[0])
        except OSError:
            pass
    try:
        candidates.append(socket.gethostbyname(socket.gethostname()))
    except OSError:
        pass
    return next((a for a in candidates if not ipaddress.ip_address(a).is_loopback), None)


def odd_model() -> pin.Model:
    """A chain of prismatic and unaligned joints under rotated placements, full inertias, armature and damping
    (what the compiled routes must handle beyond a URDF's axis-aligned revolute joints)."""
    m = pin.Model()
    rng = np.random.default_rng(3)
    joints = [pin.JointModelRZ(), pin.JointModelPrismaticUnaligned(np.array([0.6, 0.0, 0.8])),
              pin.JointModelRevoluteUnaligned(np.array([1.0, 2.0, 2.0]) / 3.0), pin.JointModelPY(),
              pin.JointModelRUBX(), pin.JointModelRevoluteUnboundedUnaligned()]
    parent = 0
    for i, jm in enumerate(joints):
        placement = pin.SE3(pin.rpy.rpyToMatrix(*rng.uniform(-1, 1, 3)), rng.uniform(-0.2, 0.2, 3))
        parent = m.addJoint(parent, jm, placement, f"j{i}")
        L = np.diag(rng.uniform(0.01, 0.05, 3))
        m.appendBodyToJoint(parent, pin.Inertia(rng.uniform(0.5, 2.0), rng.uniform(-0.1, 0.1, 3), L), pin.SE3.Identity())
    m.armature[:] = rng.uniform(0.0, 0.1, m.nv)
    m.damping[:] = rng.uniform(0.0, 0.5, m.nv)
    return m


def own_compiled_cache(tmp_path_factory: pytest.TempPathFactory, name: str) -> Iterator[None]:
    """For a module-scoped fixture: compiled libraries built into a cache folder of the module's own (so every
    run compiles), with the engine left to its default."""
    mp = pytest.MonkeyPatch()
    mp.setenv("SYNERGY_PIN_CACHE", str(tmp_path_factory.mktemp(name)))
    mp.delenv("SYNERGY_PIN_ENGINE", raising=False)
    yield
    mp.undo()
