"""A campaign's configuration: what a campaign file says, and its fingerprint.

A campaign names a comet, the meteoroid density, the gas models,
interactions and sizes whose product are the *configurations* (in that
order: configuration c = (gas, interaction, size) with sizes varying
fastest), the shape library, and the number of meteoroids per
configuration. `population.config_file` reads and validates campaign files
into a `CampaignConfig`.

The fingerprint is everything that determines the results: the
configuration without per_config, batching and paths, the content of every
shape, the integrator settings *resolved with their defaults* (a changed
default changes the trajectories, so it must change the fingerprint), and
the versions of the dynamics kernel and of the drag direction tables.
Results made under one fingerprint are never extended under another.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

from .errors import CampaignError
from .orbit import DEFAULT_RELEASE_MEASURE

ID_STRIDE = 10_000_000          # meteoroid_id = configuration * ID_STRIDE + index
DEFAULT_PER_CONFIG = 200


@dataclass(frozen=True)
class GasSpec:
    """A gas model by name with optional overridden constants (gas.gas_model)."""

    name: str
    overrides: tuple = ()           # ((key, value), ...) sorted

    def build(self):
        from meteorot_ros.physics.gas import gas_model
        return gas_model(self.name, **dict(self.overrides))

    @property
    def label(self) -> str:
        if not self.overrides:
            return self.name
        return self.name + "[" + ",".join(f"{k}={v}" for k, v in self.overrides) + "]"


@dataclass(frozen=True)
class Configuration:
    index: int
    gas: GasSpec
    interaction: str
    size: float


@dataclass(frozen=True)
class CampaignConfig:
    """A validated campaign file. Picklable: it is what the workers receive."""

    name: str
    seed: int
    per_config: int
    comet: object                    # comet.Comet
    density: float
    gas_models: tuple                # (GasSpec, ...)
    interactions: tuple
    sizes: tuple
    shape_sets: tuple                # () = every set of the library
    shapes_directory: str | None
    shadowing: bool = True
    release_measure: str = DEFAULT_RELEASE_MEASURE   # orbit.RELEASE_MEASURES
    integrator: tuple = ()           # ((key, value), ...) -> ejection.IntegratorSettings
    n_bootstrap: int = 1000
    bootstrap_seed: int = 0
    batch_size: int = 0              # 0: automatic
    reference: str | None = None     # reference campaign folder for `meteorot report`
    table_cache: str | None = None   # drag direction table cache (None: default)
    description: str = ""
    source: str = ""

    def configurations(self) -> list[Configuration]:
        out = []
        for gas in self.gas_models:
            for interaction in self.interactions:
                for size in self.sizes:
                    out.append(Configuration(len(out), gas, interaction, size))
        return out

    def settings(self):
        """The integrator settings: the file's overrides on the current defaults."""
        from meteorot_ros.physics.ejection import IntegratorSettings
        return IntegratorSettings.from_overrides(dict(self.integrator))

    def shape_paths(self) -> list[tuple[str, Path]]:
        """[(set, path)] of every shape a meteoroid may get, in draw order."""
        from meteorot_ros.shape_library.sets import shape_sets
        available = shape_sets(self.shapes_directory)
        chosen = list(self.shape_sets) or sorted(available)
        unknown = [s for s in chosen if s not in available]
        if unknown:
            raise CampaignError(f"campaign {self.name}: shapes.sets {unknown} not in the shape "
                                f"library {self.shapes_directory or 'shapes/'} (it has "
                                f"{sorted(available)})")
        return [(s, Path(p)) for s in sorted(chosen) for p in sorted(available[s])]

    def as_dict(self) -> dict:
        """The normalised configuration as plain JSON-able data."""
        return {
            "name": self.name, "description": self.description, "seed": self.seed,
            "per_config": self.per_config,
            "comet": dataclasses.asdict(self.comet),
            "meteoroid": {"density": self.density},
            "gas_models": [{"name": g.name, **({"overrides": dict(g.overrides)}
                                               if g.overrides else {})}
                           for g in self.gas_models],
            "interactions": list(self.interactions), "sizes": list(self.sizes),
            "shapes": {"sets": list(self.shape_sets), "directory": self.shapes_directory},
            "shadowing": self.shadowing, "release_measure": self.release_measure,
            "integrator": dict(self.integrator),
            "statistics": {"bootstrap": self.n_bootstrap, "seed": self.bootstrap_seed},
            "batch_size": self.batch_size, "reference": self.reference,
            "table_cache": self.table_cache,
        }

    def fingerprint(self, shapes: list[tuple[str, Path]] | None = None) -> dict:
        """Everything that determines the results (not per_config, batching, paths).

        `integrator` holds every IntegratorSettings field resolved with its
        default, not only the file's overrides.
        """
        d = self.as_dict()
        for key in ("per_config", "batch_size", "reference", "table_cache", "description",
                    "statistics", "name"):
            d.pop(key)
        d["shapes"] = {"sets": list(self.shape_sets)}
        shapes = self.shape_paths() if shapes is None else shapes
        d["shape_library"] = [[s, p.name, _file_digest(p)] for s, p in shapes]
        d["integrator"] = self.settings().resolved()
        d["kernel"] = kernel_versions()
        return json.loads(json.dumps(d))


def kernel_versions() -> dict:
    """The versions of the compiled dynamics and of the drag direction tables."""
    from meteorot_ros.physics.drag import TABLE_VERSION
    from meteorot_ros.physics.dynamics import KERNEL_VERSION
    return {"dynamics": KERNEL_VERSION, "direction_table": TABLE_VERSION}


def code_identity() -> dict:
    """Which code this is: the package version, and in a git checkout its
    commit and whether the package's files differ from it (None where it
    cannot be told). campaign.json records it for every run that writes."""
    import subprocess
    from importlib import metadata
    out = {"package_version": None, "commit": None, "modified": None}
    try:
        out["package_version"] = metadata.version("meteorot_ros")
    except metadata.PackageNotFoundError:
        pass
    root = Path(__file__).resolve().parents[2]
    if not (root / ".git").exists():
        return out
    try:
        def git(*args):
            return subprocess.run(["git", "-C", str(root), *args], capture_output=True,
                                  text=True, timeout=30, check=True).stdout.strip()
        out["commit"] = git("rev-parse", "HEAD")
        out["modified"] = bool(git("status", "--porcelain", "--untracked-files=no", "--",
                                   "meteorot_ros"))
    except (OSError, subprocess.SubprocessError):
        pass
    return out


def fingerprint_digest(fingerprint: dict) -> str:
    """A short hash of a fingerprint (for logs and parameter files)."""
    text = json.dumps(fingerprint, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def fingerprint_differences(old: dict, new: dict, prefix: str = "") -> list[str]:
    """'key: OLD -> NEW' for every leaf that differs, dotted into nested mappings.

    A key one side lacks shows as 'not recorded'.
    """
    out = []
    for key in sorted(set(old) | set(new)):
        a, b = old.get(key, _MISSING), new.get(key, _MISSING)
        if a == b:
            continue
        if isinstance(a, dict) and isinstance(b, dict):
            out.extend(fingerprint_differences(a, b, f"{prefix}{key}."))
        elif isinstance(a, dict) and b is _MISSING or isinstance(b, dict) and a is _MISSING:
            out.extend(fingerprint_differences(a if isinstance(a, dict) else {},
                                               b if isinstance(b, dict) else {},
                                               f"{prefix}{key}."))
        else:
            out.append(f"{prefix}{key}: {_show(a)} -> {_show(b)}")
    return out


_MISSING = object()


def _show(value) -> str:
    if value is _MISSING:
        return "not recorded"
    text = json.dumps(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _file_digest(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]
