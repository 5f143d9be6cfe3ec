"""Keeping DDS on this host: the environment every meteorot process runs in.

On a shared machine the default Fast DDS discovery multicasts out of every
interface and every ROS_DOMAIN_ID-0 process sees every other one. Each
process that meteorot isolates (the tests, the benchmarks, and a `meteorot
run` / `meteorot replay` whose user set none of the ROS variables below)
therefore gets (`isolated_env`):

- ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST: discovery by unicast to
  127.0.0.1 only;
- a ROS_DOMAIN_ID of its own run (kept if the caller set one, otherwise a
  fresh one drawn from 1..101 avoiding the domains other runs of this host
  hold at the moment, see `claim_domain_id`);
- a Fast DDS profile (FASTRTPS_DEFAULT_PROFILES_FILE; Fast DDS 2.14 ignores
  FASTDDS_DEFAULT_PROFILES_FILE) whose only transports are shared memory and
  UDPv4 white-listed to 127.0.0.1, so no socket binds to another interface;
- RMW_IMPLEMENTATION=rmw_fastrtps_cpp (the profile is Fast DDS's).

`run_environment` is the rule of `meteorot run` and `meteorot replay`: each
of ROS_VARIABLES that the user set is kept as it is, and only what the user
left unset is filled in, where it keeps DDS on this host without
contradicting what the user set (its docstring says exactly what).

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
from dataclasses import dataclass
from pathlib import Path

class RosEnvironmentError(ValueError):
    """A ROS environment variable whose value ROS would misread (one line naming it)."""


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
        <builtin>
          <discovery_config>
            <!-- announce every 0.5 s (Fast DDS: 3 s): a node that joins late
                 discovers the run within that, see ANNOUNCEMENT_PERIOD -->
            <leaseAnnouncement>
              <sec>0</sec>
              <nanosec>500000000</nanosec>
            </leaseAnnouncement>
          </discovery_config>
        </builtin>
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


# How often a meteorot participant announces itself (the profile's
# leaseAnnouncement). Measured here (Fast DDS 2.14.5, rmw_fastrtps_cpp 8.4): a
# plain node with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST that starts beside a
# running meteorot participant usually misses that participant's immediate
# reply to its first announcement and matches it only at its next periodic one:
# with Fast DDS's 3 s, 1.0-2.2 s in 7 of 8 tries (0.02 s in the 8th); with 0.5
# s, at most 0.64 s and mostly 0.02 s. The cost: one DATA(p) to each of the 32
# initial-peer ports of 127.0.0.1 per period.
ANNOUNCEMENT_PERIOD = 0.5           # s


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
    _add_ament_prefix(env)
    env.setdefault("PYTHONUNBUFFERED", "1")
    return env


def _add_ament_prefix(env: dict) -> None:
    """ament_index_python needs the prefix of the venv (environment spec)."""
    paths = [p for p in env.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    if sys.prefix not in paths:
        paths.append(sys.prefix)
    env["AMENT_PREFIX_PATH"] = os.pathsep.join(paths)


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


# --- the user's ROS environment: what `meteorot run` and `meteorot replay` honour ------

# the variables that choose a ROS process's middleware, domain and discovery
ROS_VARIABLES = ("RMW_IMPLEMENTATION", "ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE",
                 "ROS_STATIC_PEERS", "ROS_LOCALHOST_ONLY", "FASTRTPS_DEFAULT_PROFILES_FILE",
                 "FASTDDS_DEFAULT_PROFILES_FILE", "CYCLONEDDS_URI")
DISCOVERY_RANGES = ("OFF", "LOCALHOST", "SUBNET", "SYSTEM_DEFAULT")
FAST_DDS_RMW = "rmw_fastrtps_cpp"
# a middleware configuration of the user's own: the loopback profile would replace it
_MIDDLEWARE_FILES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE",
                     "CYCLONEDDS_URI")


def user_ros_settings(env: dict | None = None) -> dict:
    """{name: value} of the ROS_VARIABLES that `env` (default os.environ) sets.

    A variable set to the empty string counts as unset, as ROS reads it.
    """
    env = os.environ if env is None else env
    return {name: env[name] for name in ROS_VARIABLES if env.get(name, "").strip()}


def check_user_settings(settings: dict) -> None:
    """ValueError (one line, naming the variable and its value) for a value ROS
    would misread: a domain that is no integer in 0..232, an unknown discovery
    range, a profile file that does not exist."""
    domain = settings.get("ROS_DOMAIN_ID")
    if domain is not None and not (domain.strip().isdigit() and int(domain) <= 232):
        raise RosEnvironmentError(f"ROS_DOMAIN_ID={domain!r} is not a ROS domain (allowed: an "
                         f"integer in 0..232, or unset for a fresh one)")
    scope = settings.get("ROS_AUTOMATIC_DISCOVERY_RANGE")
    if scope is not None and scope not in DISCOVERY_RANGES:
        raise RosEnvironmentError(f"ROS_AUTOMATIC_DISCOVERY_RANGE={scope!r} is not a discovery range "
                         f"(allowed: {', '.join(DISCOVERY_RANGES)}, or unset for LOCALHOST)")
    for name in ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE"):
        if name in settings and not Path(settings[name]).is_file():
            raise RosEnvironmentError(f"{name}={settings[name]!r}: no such file (allowed: a Fast DDS "
                             f"XML profile file, or unset)")


def needs_fresh_domain(env: dict | None = None, domain_id: int | None = None) -> bool:
    """Whether a run must claim a domain: neither `domain_id` (an option) nor
    a ROS_DOMAIN_ID of the environment chooses one."""
    return domain_id is None and "ROS_DOMAIN_ID" not in user_ros_settings(env)


@dataclass(frozen=True)
class RunEnvironment:
    """The environment of a run's ROS processes, and where each setting came from."""

    env: dict           # the whole environment for the processes
    honoured: dict      # {name: value}: the user's settings, kept as they are
    filled: dict        # {name: value}: what meteorot set where the user set nothing

    @property
    def domain_id(self) -> int:
        return int(self.env["ROS_DOMAIN_ID"])

    @property
    def isolated(self) -> bool:
        """Nothing of the user's: the full isolation of `isolated_env`."""
        return not self.honoured

    @property
    def discovery(self) -> str:
        """The discovery range the processes run with, in words."""
        scope = self.env.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "").strip()
        if scope:
            return scope
        return ("LOCALHOST (ROS_LOCALHOST_ONLY=1)" if self.env.get("ROS_LOCALHOST_ONLY") == "1"
                else "the ROS default")

    def describe(self) -> str:
        """One line: the variables honoured, those set by meteorot, and the rule."""
        def items(d):
            return ", ".join(f"{k}={v}" for k, v in d.items()) or "none"
        head = ("honoured none (none set: the run is isolated)" if self.isolated
                else f"honoured {items(self.honoured)}")
        return (f"ROS environment: {head}; set by meteorot {items(self.filled)} "
                f"(honoured when set: {', '.join(ROS_VARIABLES)})")


def run_environment(base: dict | None = None, *, domain_id: int | None = None,
                    fresh_domain: int | None = None) -> RunEnvironment:
    """The environment of the ROS processes of `meteorot run` / `meteorot replay`.

    Every one of ROS_VARIABLES that `base` (default os.environ) sets is kept
    as it is; `domain_id` (a --domain-id option) is the user's ROS_DOMAIN_ID
    and wins over the environment's. Of what the user left unset, meteorot
    sets:
    - ROS_DOMAIN_ID: `fresh_domain` (claimed with `claim_domain_id`; never
      the shared default 0);
    - ROS_AUTOMATIC_DISCOVERY_RANGE: LOCALHOST, unless ROS_LOCALHOST_ONLY is
      set (then that is the user's choice of range). With ROS_STATIC_PEERS,
      LOCALHOST means: the peers and this host, no multicast;
    - the loopback profile (FASTRTPS_DEFAULT_PROFILES_FILE), and
      RMW_IMPLEMENTATION=rmw_fastrtps_cpp when unset, only where nothing
      contradicts it: no profile file or CYCLONEDDS_URI of the user's, a Fast
      DDS RMW (or none chosen), no static peers (another host is unreachable
      from loopback sockets) and a LOCALHOST range.
    With none of ROS_VARIABLES set this is `isolated_env` (the same values).
    ValueError (one line) for a user's value ROS would misread.
    """
    env = dict(os.environ if base is None else base)
    user = user_ros_settings(env)
    if domain_id is not None:
        user["ROS_DOMAIN_ID"] = str(int(domain_id))
    check_user_settings(user)
    filled = {}
    if "ROS_DOMAIN_ID" not in user:
        if fresh_domain is None:
            raise ValueError("run_environment needs a fresh_domain (claim one with "
                             "claim_domain_id()) when the environment sets no ROS_DOMAIN_ID")
        filled["ROS_DOMAIN_ID"] = str(int(fresh_domain))
    if "ROS_AUTOMATIC_DISCOVERY_RANGE" not in user and "ROS_LOCALHOST_ONLY" not in user:
        filled["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    localhost = (user.get("ROS_AUTOMATIC_DISCOVERY_RANGE") == "LOCALHOST"
                 or "ROS_AUTOMATIC_DISCOVERY_RANGE" in filled
                 or ("ROS_AUTOMATIC_DISCOVERY_RANGE" not in user
                     and user.get("ROS_LOCALHOST_ONLY") == "1"))
    fast_dds = user.get("RMW_IMPLEMENTATION", FAST_DDS_RMW).startswith("rmw_fastrtps")
    if (localhost and fast_dds and "ROS_STATIC_PEERS" not in user
            and not any(name in user for name in _MIDDLEWARE_FILES)):
        if "RMW_IMPLEMENTATION" not in user:
            filled["RMW_IMPLEMENTATION"] = FAST_DDS_RMW
        filled["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(profile_path())
    for name in ROS_VARIABLES:          # an empty leftover is unset, as ROS reads it
        if name not in user and not env.get(name, "").strip():
            env.pop(name, None)
    env.update(user)
    env.update(filled)
    _add_ament_prefix(env)
    env.setdefault("PYTHONUNBUFFERED", "1")
    honoured = {name: user[name] for name in ROS_VARIABLES if name in user}
    return RunEnvironment(env, honoured, filled)


def apply_run_environment(env: dict) -> None:
    """Make the ROS variables of os.environ those of `env` (a `RunEnvironment`'s
    env), before rclpy.init in this process."""
    for name in (*ROS_VARIABLES, "AMENT_PREFIX_PATH"):
        if name in env:
            os.environ[name] = env[name]
        else:
            os.environ.pop(name, None)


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
