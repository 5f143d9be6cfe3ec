"""Keeping DDS on this host: the environment every meteorot process runs in.

On a shared machine the default Fast DDS discovery multicasts out of every
interface and every ROS_DOMAIN_ID-0 process sees every other one. Each
process that meteorot starts (the `meteorot run` pair, the tests, replay)
therefore gets:

- ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST: discovery by unicast to
  127.0.0.1 only;
- a ROS_DOMAIN_ID of its own run (kept if the caller set one, otherwise a
  fresh one drawn from 1..101 avoiding the domains other runs of this host
  hold at the moment, see `claim_domain_id`);
- a Fast DDS profile (FASTRTPS_DEFAULT_PROFILES_FILE; Fast DDS 2.14 ignores
  FASTDDS_DEFAULT_PROFILES_FILE) whose only transports are shared memory and
  UDPv4 white-listed to 127.0.0.1, so no socket binds to another interface;
- RMW_IMPLEMENTATION=rmw_fastrtps_cpp (the profile is Fast DDS's).

The strongest isolation, a private network namespace with only `lo` up, is
`netns_command(cmd)`: the tests use it when the host allows it.

This module never imports rclpy: it prepares environments for processes.
"""

from __future__ import annotations

import fcntl
import os
import random
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

DOMAIN_ID_RANGE = (1, 101)          # inclusive; 0 is everybody's default
_LOCK_DIR = Path(tempfile.gettempdir()) / "meteorot_dds_domains"

PROFILE_XML = """<?xml version="1.0" encoding="UTF-8" ?>
<!-- meteorot: Fast DDS restricted to shared memory and loopback UDP. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>meteorot_shm</transport_id>
        <type>SHM</type>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>meteorot_loopback</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="meteorot_loopback_only" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>meteorot_shm</transport_id>
          <transport_id>meteorot_loopback</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
"""


def profile_path() -> Path:
    """The loopback/SHM-only Fast DDS profile, written once per user."""
    folder = Path(tempfile.gettempdir()) / f"meteorot_dds_{os.getuid()}"
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "fastdds_loopback_only.xml"
    if not path.is_file() or path.read_text() != PROFILE_XML:
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(PROFILE_XML)
        tmp.replace(path)
    return path


class DomainClaim:
    """An exclusive hold on one ROS_DOMAIN_ID among the runs of this host.

    The hold is an flock on a per-domain file: it disappears with the
    process that holds it, so a crashed run never leaks its domain.
    """

    def __init__(self, domain_id: int, handle):
        self.domain_id = domain_id
        self._handle = handle

    def release(self) -> None:
        if self._handle is not None:
            try:
                fcntl.flock(self._handle, fcntl.LOCK_UN)
            finally:
                self._handle.close()
                self._handle = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.release()


def claim_domain_id(rng: random.Random | None = None) -> DomainClaim:
    """A fresh ROS_DOMAIN_ID in 1..101 that no other run here holds now."""
    rng = rng or random.Random()
    _LOCK_DIR.mkdir(parents=True, exist_ok=True)
    candidates = list(range(DOMAIN_ID_RANGE[0], DOMAIN_ID_RANGE[1] + 1))
    rng.shuffle(candidates)
    for domain_id in candidates:
        handle = open(_LOCK_DIR / f"{domain_id}.lock", "a+")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        return DomainClaim(domain_id, handle)
    raise RuntimeError("no free ROS_DOMAIN_ID in 1..101 on this host")


def isolated_env(domain_id: int | None = None, *, base: dict | None = None,
                 loopback_profile: bool = True) -> dict:
    """The environment for a meteorot ROS process (a copy; `base` untouched).

    `domain_id` None keeps the ROS_DOMAIN_ID of `base` if it has one; if not,
    the caller should have claimed one (`claim_domain_id`): this function
    refuses to fall back on the shared default domain 0.
    """
    env = dict(os.environ if base is None else base)
    if domain_id is None:
        if "ROS_DOMAIN_ID" not in env:
            raise ValueError("isolated_env needs a ROS_DOMAIN_ID (claim one with "
                             "claim_domain_id())")
        domain_id = int(env["ROS_DOMAIN_ID"])
    if not DOMAIN_ID_RANGE[0] <= int(domain_id) <= 232:
        raise ValueError(f"ROS_DOMAIN_ID must be in 1..232, got {domain_id!r}")
    env["ROS_DOMAIN_ID"] = str(int(domain_id))
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_STATIC_PEERS", None)
    env.pop("ROS_LOCALHOST_ONLY", None)      # deprecated in Jazzy; RANGE wins
    env["RMW_IMPLEMENTATION"] = "rmw_fastrtps_cpp"
    if loopback_profile:
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(profile_path())
        env.pop("FASTDDS_DEFAULT_PROFILES_FILE", None)
    # ament_index_python needs the prefix of the venv (environment spec)
    prefix = sys.prefix
    paths = [p for p in env.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    if prefix not in paths:
        paths.append(prefix)
    env["AMENT_PREFIX_PATH"] = os.pathsep.join(paths)
    env.setdefault("PYTHONUNBUFFERED", "1")
    return env


def apply_to_current_process(domain_id: int | None = None) -> dict:
    """Set the isolation variables in os.environ (before rclpy.init)."""
    env = isolated_env(domain_id)
    for key in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE",
                "RMW_IMPLEMENTATION", "FASTRTPS_DEFAULT_PROFILES_FILE",
                "AMENT_PREFIX_PATH"):
        if key in env:
            os.environ[key] = env[key]
    for key in ("ROS_STATIC_PEERS", "ROS_LOCALHOST_ONLY", "FASTDDS_DEFAULT_PROFILES_FILE"):
        os.environ.pop(key, None)
    return env


_NETNS_OK: bool | None = None


def netns_available() -> bool:
    """Whether `unshare --net` can give this user a private network namespace."""
    global _NETNS_OK
    if _NETNS_OK is None:
        unshare = shutil.which("unshare")
        ok = False
        if unshare and shutil.which("ip"):
            for flags in (["--net"], ["-rn"]):
                try:
                    result = subprocess.run(
                        [unshare, *flags, "sh", "-c", "ip link set lo up"],
                        capture_output=True, timeout=10)
                    if result.returncode == 0:
                        ok = True
                        break
                except (OSError, subprocess.TimeoutExpired):
                    pass
        _NETNS_OK = ok
    return _NETNS_OK


def netns_command(command: list[str]) -> list[str]:
    """`command` wrapped to run in a private network namespace with only lo.

    Everything started inside (children included) shares that namespace,
    so the whole pair of nodes talks over its own loopback and nothing can
    leave it. Raises RuntimeError if namespaces are not available.
    """
    if not netns_available():
        raise RuntimeError("private network namespaces are not available here")
    flags = ["--net"] if os.getuid() == 0 else ["-rn"]
    return ["unshare", *flags, "sh", "-c", 'ip link set lo up && exec "$@"', "sh",
            *[str(part) for part in command]]
