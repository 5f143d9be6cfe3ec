"""Monte Carlo campaigns: configurations, seeds, executors, checkpointing.

A campaign file (YAML, see config/table1.yaml) names a comet, the meteoroid
density, the gas models, interactions and sizes whose product are the
*configurations* (in that order: configuration c = (gas, interaction, size)
with sizes varying fastest), the shape library, and the number of meteoroids
per configuration. `load_config` validates every value and names the bad
one.

Randomness. Meteoroid i of configuration c draws everything from its own
generator, `numpy.random.default_rng(SeedSequence(seed, spawn_key=(c, i)))`,
in a fixed order: the shape (uniform over all shapes of the chosen sets,
sorted by set and file name), the attitude (`ejection.random_attitude`), the
release point (`orbit.ReleaseSampler`, production-weighted on the comet's
orbit). Results therefore never depend on which worker ran what, on the
batch size or on the executor: serial, W local processes and a Dask cluster
give the same table, bit for bit (except `wall_time`).

Checkpointing. The results are a Parquet dataset, the folder
`<out>/results.parquet/` (`pandas.read_parquet` reads it whole). Every
completed batch of meteoroids becomes one part file
`part-c<config>-i<first>-<stop>.parquet`, written to a hidden temporary file
and renamed into place (atomic on POSIX), by the coordinating process only.
A campaign killed at any moment -- SIGKILL included -- therefore leaves only
complete part files; the next call reads the part names, schedules exactly
the missing meteoroids and so loses and duplicates nothing. `campaign.json`
records the configuration; resuming into a folder that holds a different
campaign is refused, naming the difference (only `per_config` may grow).
A lock file stops two coordinators from writing to the same folder.

Workers cache per process: the gas models and release samplers per
configuration, each Body per (shape, size) and each drag direction table per
shape (`drag.DirectionTable.for_body`, also cached on disk).
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import math
import os
import re
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

CAMPAIGN_FILE = "campaign.json"
RESULTS_DIR = "results.parquet"
LOCK_FILE = ".campaign.lock"
PART_PATTERN = re.compile(r"^part-c(\d+)-i(\d+)-(\d+)\.parquet$")
ID_STRIDE = 10_000_000          # meteoroid_id = configuration * ID_STRIDE + index
EXTRA_COLUMNS = ("configuration", "index")
DEFAULT_PER_CONFIG = 200
MAX_BATCH = 16

# the keys of a campaign file; anything else is refused (typos must not pass)
TOP_LEVEL_KEYS = ("name", "description", "seed", "per_config", "comet", "meteoroid",
                  "gas_models", "interactions", "sizes", "shapes", "shadowing",
                  "integrator", "statistics", "batch_size", "reference", "table_cache")
COMET_KEYS = ("name", "radius", "mass", "perihelion_au", "semi_major_axis_au")


# ---------------------------------------------------------------------------
# configuration
# ---------------------------------------------------------------------------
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
        from meteorot_ros.physics.ejection import IntegratorSettings
        return IntegratorSettings(**dict(self.integrator))

    def shape_paths(self) -> list[tuple[str, Path]]:
        """[(set, path)] of every shape a meteoroid may get, in draw order."""
        from meteorot_ros.shape_library.sets import shape_sets
        available = shape_sets(self.shapes_directory)
        chosen = list(self.shape_sets) or sorted(available)
        unknown = [s for s in chosen if s not in available]
        if unknown:
            raise ValueError(f"campaign {self.name}: shapes.sets {unknown} not in the shape "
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
            "shadowing": self.shadowing, "integrator": dict(self.integrator),
            "statistics": {"bootstrap": self.n_bootstrap, "seed": self.bootstrap_seed},
            "batch_size": self.batch_size, "reference": self.reference,
            "table_cache": self.table_cache,
        }

    def fingerprint(self, shapes: list[tuple[str, Path]] | None = None) -> dict:
        """Everything that determines the results (not per_config, batching, paths)."""
        d = self.as_dict()
        for key in ("per_config", "batch_size", "reference", "table_cache", "description",
                    "statistics", "name"):
            d.pop(key)
        d["shapes"] = {"sets": list(self.shape_sets)}
        shapes = self.shape_paths() if shapes is None else shapes
        d["shape_library"] = [[s, p.name, _file_digest(p)] for s, p in shapes]
        from meteorot_ros.physics.drag import TABLE_VERSION
        from meteorot_ros.physics.dynamics import KERNEL_VERSION
        d["kernel"] = {"dynamics": KERNEL_VERSION, "direction_table": TABLE_VERSION}
        return json.loads(json.dumps(d))


def _file_digest(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]


def _fail(source, where, message):
    raise ValueError(f"{source}: {where}: {message}")


def _number(source, where, value, *, low=None, high=None, integer=False, strict_low=True):
    if isinstance(value, str) and not integer:
        try:                          # YAML 1.1 reads 9.2e13 (no sign, no dot) as text
            value = float(value)
        except ValueError:
            pass
    ok_type = isinstance(value, int) if integer else isinstance(value, (int, float))
    if isinstance(value, bool) or not ok_type or not math.isfinite(value):
        _fail(source, where, f"must be {'an integer' if integer else 'a finite number'}, "
                             f"got {value!r}")
    if low is not None and (value <= low if strict_low else value < low):
        _fail(source, where, f"must be {'>' if strict_low else '>='} {low}, got {value!r}")
    if high is not None and value > high:
        _fail(source, where, f"must be <= {high}, got {value!r}")
    return int(value) if integer else float(value)


def _list(source, where, value):
    if isinstance(value, (str, bytes)) or not isinstance(value, (list, tuple)) or not value:
        _fail(source, where, f"must be a non-empty list, got {value!r}")
    return list(value)


def parse_config(raw: dict, source: str = "<campaign>", base_dir: Path | None = None
                 ) -> CampaignConfig:
    """Validate a campaign mapping (as read from YAML); ValueError naming a bad value."""
    from meteorot_ros.physics.comet import Comet
    from meteorot_ros.physics.drag import INTERACTIONS
    from meteorot_ros.physics.ejection import IntegratorSettings

    if not isinstance(raw, dict):
        raise ValueError(f"{source}: a campaign file must be a mapping, got {type(raw).__name__}")
    unknown = sorted(set(raw) - set(TOP_LEVEL_KEYS))
    if unknown:
        _fail(source, unknown[0], f"unknown key (allowed: {', '.join(TOP_LEVEL_KEYS)})")
    name = raw.get("name") or Path(source).stem
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9_.+-]+", name):
        _fail(source, "name", f"must be a word of letters, digits and _.+-, got {name!r}")
    seed = _number(source, "seed", raw.get("seed", 0), low=0, integer=True, strict_low=False)
    per_config = _number(source, "per_config", raw.get("per_config", DEFAULT_PER_CONFIG),
                         low=0, high=ID_STRIDE - 1, integer=True)

    comet_raw = raw.get("comet", {}) or {}
    if isinstance(comet_raw, str):
        if comet_raw.lower() not in ("encke", "2p/encke", "2p"):
            _fail(source, "comet", f"unknown preset {comet_raw!r} (give the fields "
                                   f"{', '.join(COMET_KEYS)} or 'encke')")
        comet_raw = {}
    if not isinstance(comet_raw, dict):
        _fail(source, "comet", f"must be a mapping of {', '.join(COMET_KEYS)}")
    bad = sorted(set(comet_raw) - set(COMET_KEYS))
    if bad:
        _fail(source, f"comet.{bad[0]}", f"unknown key (allowed: {', '.join(COMET_KEYS)})")
    comet_values = {}
    for key in COMET_KEYS[1:]:
        if key in comet_raw:
            comet_values[key] = _number(source, f"comet.{key}", comet_raw[key], low=0.0)
    try:
        comet = Comet(name=str(comet_raw.get("name", "2P/Encke")), **comet_values)
    except ValueError as exc:
        _fail(source, "comet", str(exc))

    meteoroid = raw.get("meteoroid", {}) or {}
    if not isinstance(meteoroid, dict) or sorted(set(meteoroid) - {"density"}):
        _fail(source, "meteoroid", f"must be a mapping with the key density, got {meteoroid!r}")
    density = _number(source, "meteoroid.density", meteoroid.get("density", 1600.0), low=0.0)

    gases = []
    for k, item in enumerate(_list(source, "gas_models", raw.get("gas_models"))):
        where = f"gas_models[{k}]"
        if isinstance(item, str):
            item = {"name": item}
        if not isinstance(item, dict) or "name" not in item or \
                sorted(set(item) - {"name", "overrides"}):
            _fail(source, where, f"must be a model name or {{name, overrides}}, got {item!r}")
        overrides = item.get("overrides") or {}
        if not isinstance(overrides, dict):
            _fail(source, f"{where}.overrides", f"must be a mapping, got {overrides!r}")
        spec = GasSpec(str(item["name"]), tuple(sorted(
            (str(key), tuple(v) if isinstance(v, list) else v) for key, v in overrides.items())))
        try:
            spec.build()
        except (ValueError, TypeError) as exc:
            _fail(source, where, str(exc))
        if spec in gases:
            _fail(source, where, f"{spec.label} is listed twice")
        gases.append(spec)
    labels = [g.label for g in gases]
    if len(set(g.name for g in gases)) != len(gases):
        _fail(source, "gas_models", f"each model name may appear once (statistics are keyed "
                                    f"by name), got {labels}")

    interactions = []
    for k, item in enumerate(_list(source, "interactions", raw.get("interactions"))):
        if item not in INTERACTIONS:
            _fail(source, f"interactions[{k}]", f"must be one of {', '.join(INTERACTIONS)}, "
                                                f"got {item!r}")
        if item in interactions:
            _fail(source, f"interactions[{k}]", f"{item!r} is listed twice")
        interactions.append(item)
    sizes = []
    for k, item in enumerate(_list(source, "sizes", raw.get("sizes"))):
        value = _number(source, f"sizes[{k}]", item, low=0.0, high=10.0)
        if value in sizes:
            _fail(source, f"sizes[{k}]", f"{value!r} is listed twice")
        sizes.append(value)

    shapes = raw.get("shapes", {}) or {}
    if not isinstance(shapes, dict) or sorted(set(shapes) - {"sets", "directory"}):
        _fail(source, "shapes", f"must be a mapping with the keys sets, directory, got {shapes!r}")
    sets = shapes.get("sets") or []
    if isinstance(sets, str) or not all(isinstance(s, str) for s in sets):
        _fail(source, "shapes.sets", f"must be a list of set names, got {sets!r}")
    directory = shapes.get("directory")
    if directory is not None:
        if not isinstance(directory, str) or not directory:
            _fail(source, "shapes.directory", f"must be a path, got {directory!r}")
        path = Path(directory).expanduser()
        if not path.is_absolute() and base_dir is not None and (base_dir / path).is_dir():
            path = base_dir / path
        directory = str(path.resolve())

    shadowing = raw.get("shadowing", True)
    if not isinstance(shadowing, bool):
        _fail(source, "shadowing", f"must be true or false, got {shadowing!r}")

    integrator = raw.get("integrator", {}) or {}
    if not isinstance(integrator, dict):
        _fail(source, "integrator", f"must be a mapping, got {integrator!r}")
    allowed = [f.name for f in dataclasses.fields(IntegratorSettings)]
    bad = sorted(set(integrator) - set(allowed))
    if bad:
        _fail(source, f"integrator.{bad[0]}", f"unknown setting (allowed: {', '.join(allowed)})")
    try:
        IntegratorSettings(**integrator)
    except (ValueError, TypeError) as exc:
        _fail(source, "integrator", str(exc))

    stats = raw.get("statistics", {}) or {}
    if not isinstance(stats, dict) or sorted(set(stats) - {"bootstrap", "seed"}):
        _fail(source, "statistics", f"must be a mapping with the keys bootstrap, seed, "
                                    f"got {stats!r}")
    n_boot = _number(source, "statistics.bootstrap", stats.get("bootstrap", 1000), low=0,
                     high=100000, integer=True, strict_low=False)
    boot_seed = _number(source, "statistics.seed", stats.get("seed", 0), low=0, integer=True,
                        strict_low=False)
    batch = _number(source, "batch_size", raw.get("batch_size", 0), low=0, high=100000,
                    integer=True, strict_low=False)
    reference = raw.get("reference")
    if reference is not None and (not isinstance(reference, str) or not reference):
        _fail(source, "reference", f"must be a path to a campaign folder, got {reference!r}")
    cache = raw.get("table_cache")
    if cache is not None and (not isinstance(cache, str) or not cache):
        _fail(source, "table_cache", f"must be a folder path, got {cache!r}")
    description = raw.get("description", "") or ""
    if not isinstance(description, str):
        _fail(source, "description", f"must be text, got {description!r}")
    return CampaignConfig(
        name=name, seed=seed, per_config=per_config, comet=comet, density=density,
        gas_models=tuple(gases), interactions=tuple(interactions), sizes=tuple(sizes),
        shape_sets=tuple(sets), shapes_directory=directory, shadowing=shadowing,
        integrator=tuple(sorted(integrator.items())), n_bootstrap=n_boot,
        bootstrap_seed=boot_seed, batch_size=batch, reference=reference, table_cache=cache,
        description=description.strip(), source=str(source))


def load_config(path) -> CampaignConfig:
    """Read and validate a campaign YAML file."""
    import yaml
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"campaign file {path}: no such file")
    try:
        raw = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ValueError(f"campaign file {path}: not valid YAML ({exc})") from None
    return parse_config(raw, str(path), base_dir=path.resolve().parent)


def config_from_dict(data: dict) -> CampaignConfig:
    """Inverse of `CampaignConfig.as_dict` (used on campaign.json)."""
    return parse_config(dict(data), data.get("name", "<campaign.json>"))


# ---------------------------------------------------------------------------
# one meteoroid
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class MeteoroidDraw:
    """Everything random about meteoroid (c, i), drawn from its own generator."""

    configuration: int
    index: int
    shape_index: int
    attitude: tuple                 # (x, y, z, w)
    r_au: float
    true_anomaly: float             # [deg]
    seed: int                       # 63-bit integer recorded in the FinalState

    @property
    def meteoroid_id(self) -> int:
        return self.configuration * ID_STRIDE + self.index


def meteoroid_seed_sequence(seed: int, configuration: int, index: int) -> np.random.SeedSequence:
    return np.random.SeedSequence(int(seed), spawn_key=(int(configuration), int(index)))


def draw_meteoroid(seed: int, configuration: int, index: int, n_shapes: int,
                   sampler) -> MeteoroidDraw:
    """Shape index, attitude and release of meteoroid `index` of `configuration`."""
    from meteorot_ros.physics.ejection import random_attitude
    sequence = meteoroid_seed_sequence(seed, configuration, index)
    rng = np.random.default_rng(sequence)
    shape_index = int(rng.integers(n_shapes))
    attitude = tuple(float(x) for x in random_attitude(rng))
    r_au, nu = sampler.sample(rng)
    recorded = int(sequence.generate_state(1, np.uint64)[0] >> np.uint64(1))
    return MeteoroidDraw(configuration, index, shape_index, attitude, r_au, nu, recorded)


class WorkerContext:
    """Per-process caches for one campaign: gas models, samplers, bodies, tables."""

    def __init__(self, config: CampaignConfig):
        from .orbit import KeplerOrbit, ReleaseSampler
        self.config = config
        self.configurations = config.configurations()
        self.shapes = config.shape_paths()
        self.settings = config.settings()
        self.gas = {g: g.build() for g in config.gas_models}
        orbit = KeplerOrbit.of(config.comet)
        self.samplers = {g: ReleaseSampler(orbit, model) for g, model in self.gas.items()}
        self._bodies = {}
        self._tables = {}

    def body(self, shape_index: int, size: float):
        key = (shape_index, size)
        if key not in self._bodies:
            from meteorot_ros.physics.body import load_body
            shape_set, path = self.shapes[shape_index]
            self._bodies[key] = load_body(path, size, self.config.density, shape_set=shape_set)
        return self._bodies[key]

    def table(self, body):
        from meteorot_ros.physics.drag import DirectionTable
        key = (body.content_hash, self.config.shadowing, self.settings.table_resolution)
        if key not in self._tables:
            self._tables[key] = DirectionTable.for_body(
                body, self.config.shadowing, self.config.table_cache,
                self.settings.table_resolution)
        return self._tables[key]

    def simulate(self, configuration: int, index: int) -> dict:
        """Meteoroid (configuration, index) end to end -> its results row."""
        from meteorot_ros.physics.ejection import Release, eject
        conf = self.configurations[configuration]
        draw = draw_meteoroid(self.config.seed, configuration, index, len(self.shapes),
                              self.samplers[conf.gas])
        body = self.body(draw.shape_index, conf.size)
        state = eject(body, self.config.comet, self.gas[conf.gas], conf.interaction,
                      Release(draw.r_au, draw.true_anomaly), np.array(draw.attitude),
                      shadowing=self.config.shadowing, settings=self.settings,
                      meteoroid_id=draw.meteoroid_id, seed=draw.seed, table=self.table(body))
        row = state.as_row()
        row["configuration"] = configuration
        row["index"] = index
        return row


_CONTEXTS: dict[str, WorkerContext] = {}


def _context(config: CampaignConfig) -> WorkerContext:
    key = json.dumps(config.as_dict(), sort_keys=True)
    if key not in _CONTEXTS:
        _CONTEXTS.clear()            # one campaign at a time per worker
        _CONTEXTS[key] = WorkerContext(config)
    return _CONTEXTS[key]


def run_batch(config: CampaignConfig, configuration: int, indices) -> list[dict]:
    """The rows of meteoroids `indices` of `configuration` (a worker's unit of work)."""
    ctx = _context(config)
    return [ctx.simulate(configuration, int(i)) for i in indices]


def _run_batch_task(configuration, indices):
    return run_batch(_WORKER_CONFIG, configuration, indices)


_WORKER_CONFIG: CampaignConfig | None = None


def _init_worker(config: CampaignConfig, path: list[str]):
    global _WORKER_CONFIG
    for entry in reversed(path):
        if entry not in sys.path:
            sys.path.insert(0, entry)
    _WORKER_CONFIG = config
    _context(config)                 # load samplers before the first task


# ---------------------------------------------------------------------------
# the results store
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class Batch:
    configuration: int
    start: int
    stop: int                       # exclusive

    @property
    def indices(self) -> range:
        return range(self.start, self.stop)

    @property
    def size(self) -> int:
        return self.stop - self.start

    @property
    def filename(self) -> str:
        return f"part-c{self.configuration:03d}-i{self.start:07d}-{self.stop:07d}.parquet"


def result_columns() -> list[str]:
    from meteorot_ros.physics.final_state import FinalState
    return FinalState.field_names() + list(EXTRA_COLUMNS)


class ResultsStore:
    """The campaign folder: campaign.json, the Parquet part files, the lock."""

    def __init__(self, out_dir):
        self.root = Path(out_dir)
        self.results = self.root / RESULTS_DIR

    @property
    def manifest_path(self) -> Path:
        return self.root / CAMPAIGN_FILE

    def exists(self) -> bool:
        return self.manifest_path.is_file()

    def read_manifest(self) -> dict:
        if not self.exists():
            raise ValueError(f"{self.root}: not a campaign folder (no {CAMPAIGN_FILE})")
        return json.loads(self.manifest_path.read_text())

    def write_manifest(self, manifest: dict) -> None:
        self.root.mkdir(parents=True, exist_ok=True)
        _atomic_write_bytes(self.manifest_path,
                            (json.dumps(manifest, indent=2, sort_keys=True) + "\n").encode())

    def batches(self) -> list[Batch]:
        """The completed batches, from the part file names."""
        if not self.results.is_dir():
            return []
        out = []
        for p in sorted(self.results.iterdir()):
            m = PART_PATTERN.match(p.name)
            if m:
                out.append(Batch(int(m.group(1)), int(m.group(2)), int(m.group(3))))
        return out

    def completed(self) -> dict[int, set]:
        done: dict[int, set] = {}
        for b in self.batches():
            done.setdefault(b.configuration, set()).update(b.indices)
        return done

    def clean_temporaries(self) -> int:
        """Remove half-written temporary files a killed run left behind."""
        n = 0
        if self.results.is_dir():
            for p in self.results.iterdir():
                if p.name.startswith(".tmp-"):
                    p.unlink(missing_ok=True)
                    n += 1
        return n

    def write_batch(self, batch: Batch, rows: list[dict]) -> Path:
        import pandas as pd
        if len(rows) != batch.size:
            raise RuntimeError(f"batch {batch} returned {len(rows)} rows")
        self.results.mkdir(parents=True, exist_ok=True)
        frame = pd.DataFrame(rows, columns=result_columns())
        target = self.results / batch.filename
        tmp = self.results / f".tmp-{batch.filename}.{os.getpid()}"
        try:
            with open(tmp, "wb") as handle:
                frame.to_parquet(handle, index=False, engine="pyarrow")
                handle.flush()
                os.fsync(handle.fileno())
            os.replace(tmp, target)
        except OSError as exc:
            # a full disk: the part is not written; what is checkpointed stays,
            # and a later run (after space is freed) resumes with this batch
            tmp.unlink(missing_ok=True)
            kept = len(self.batches())
            raise OSError(exc.errno, f"cannot write campaign results {target}: "
                          f"{exc.strerror or exc}; the {len(rows)} meteoroid(s) of that batch "
                          f"are not saved, the {kept} part file(s) already written are kept; "
                          f"free some space and run the campaign again to resume") from None
        _fsync_dir(self.results)
        return target

    def read(self):
        """Every stored row as one DataFrame, sorted by (configuration, index)."""
        import pandas as pd
        parts = [self.results / b.filename for b in self.batches()]
        if not parts:
            return pd.DataFrame(columns=result_columns())
        frame = pd.concat([pd.read_parquet(p) for p in parts], ignore_index=True)
        dup = frame.duplicated(["configuration", "index"])
        if dup.any():
            raise ValueError(f"{self.results}: {int(dup.sum())} duplicated meteoroids "
                             f"(overlapping part files)")
        return frame.sort_values(["configuration", "index"], kind="stable",
                                 ignore_index=True)

    @contextlib.contextmanager
    def lock(self):
        import fcntl
        self.root.mkdir(parents=True, exist_ok=True)
        handle = open(self.root / LOCK_FILE, "w")
        try:
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                raise ValueError(f"{self.root}: another campaign is writing to this folder "
                                 f"(lock held)") from None
            yield
        finally:
            handle.close()


def _atomic_write_bytes(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".tmp-{path.name}.{os.getpid()}")
    with open(tmp, "wb") as handle:
        handle.write(data)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(tmp, path)


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def plan_batches(config: CampaignConfig, per_config: int, done: dict[int, set],
                 batch_size: int) -> list[Batch]:
    """Contiguous runs of missing meteoroids, at most batch_size each, interleaved."""
    per_conf = []
    for conf in config.configurations():
        have = done.get(conf.index, set())
        runs, start = [], None
        for i in range(per_config + 1):
            missing = i < per_config and i not in have
            if missing and start is None:
                start = i
            if start is not None and (not missing or i - start == batch_size):
                runs.append(Batch(conf.index, start, i))
                start = i if missing else None
        per_conf.append(runs)
    # round-robin over configurations: expensive sizes spread over the run
    out = []
    for k in range(max((len(r) for r in per_conf), default=0)):
        out.extend(r[k] for r in per_conf if k < len(r))
    return out


def auto_batch_size(missing: int, workers: int) -> int:
    return int(max(1, min(MAX_BATCH, math.ceil(missing / max(1, 8 * workers)))))


# ---------------------------------------------------------------------------
# executors
# ---------------------------------------------------------------------------
def _execute_serial(config, batches, on_done):
    for batch in batches:
        on_done(batch, run_batch(config, batch.configuration, list(batch.indices)))


def _execute_processes(config, batches, workers, on_done):
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=context,
                             initializer=_init_worker,
                             initargs=(config, list(sys.path))) as pool:
        pending = {}
        queue = list(batches)
        try:
            # keep a bounded number of batches in flight so results stream out in order
            while queue or pending:
                while queue and len(pending) < 4 * workers:
                    batch = queue.pop(0)
                    future = pool.submit(_run_batch_task, batch.configuration,
                                         list(batch.indices))
                    pending[future] = batch
                finished, _ = wait(pending, return_when=FIRST_COMPLETED)
                for future in finished:
                    on_done(pending.pop(future), future.result())
        except BaseException:
            for future in pending:
                future.cancel()
            pool.shutdown(wait=False, cancel_futures=True)
            raise


def _execute_dask(config, batches, address, on_done):
    import uuid
    from distributed import Client, as_completed
    token = uuid.uuid4().hex[:12]
    with Client(address, timeout="30s") as client:
        remote_config = client.scatter(config, broadcast=True)
        futures = {}
        for batch in batches:
            future = client.submit(run_batch, remote_config, batch.configuration,
                                   list(batch.indices), pure=False,
                                   key=f"meteorot-{config.name}-{batch.filename}-{token}")
            futures[future] = batch
        try:
            for future in as_completed(futures):
                on_done(futures[future], future.result())
        except BaseException:
            client.cancel(list(futures))
            raise


# ---------------------------------------------------------------------------
# the campaign
# ---------------------------------------------------------------------------
@dataclass
class CampaignRun:
    """What one `run_campaign` call did."""

    out_dir: Path
    total: int                      # meteoroids wanted (configurations x per_config)
    already_done: int               # found in the folder at the start
    simulated: int                  # run by this call
    batches: int
    wall_time: float                # [s]
    executor: str
    report: dict = field(default_factory=dict)


def run_campaign(config: CampaignConfig, out_dir, *, per_config: int | None = None,
                 workers: int = 1, scheduler: str | None = None, progress: bool = True,
                 batch_size: int | None = None, report: bool = True,
                 stop_after_batches: int | None = None) -> CampaignRun:
    """Run (or resume) a campaign into `out_dir`; write the report at the end.

    `stop_after_batches` ends the call after that many batches (tests, partial runs).
    """
    from tqdm import tqdm

    per_config = config.per_config if per_config is None else int(per_config)
    if not 0 < per_config < ID_STRIDE:
        raise ValueError(f"--per-config must be in 1..{ID_STRIDE - 1}, got {per_config!r}")
    workers = int(workers)
    if workers < 1:
        raise ValueError(f"--workers must be >= 1, got {workers!r}")
    store = ResultsStore(out_dir)
    started = time.perf_counter()
    shapes = config.shape_paths()
    if not shapes:
        raise ValueError(f"campaign {config.name}: the shape library is empty")
    fingerprint = config.fingerprint(shapes)
    with store.lock():
        if store.exists():
            manifest = store.read_manifest()
            old = manifest.get("fingerprint", {})
            if old != fingerprint:
                diff = sorted(k for k in set(old) | set(fingerprint)
                              if old.get(k) != fingerprint.get(k))
                if "kernel" in diff:
                    raise ValueError(
                        f"{store.root} holds results of campaign {manifest.get('name')!r} made "
                        f"by physics kernel {old.get('kernel', {'dynamics': 1})} (this is "
                        f"{fingerprint['kernel']}): their trajectories differ, so they cannot "
                        f"be extended; use another --out folder")
                raise ValueError(
                    f"{store.root} holds campaign {manifest.get('name')!r} with a different "
                    f"configuration ({', '.join(diff)} differ); use another --out folder")
            manifest["per_config"] = max(int(manifest.get("per_config", 0)), per_config)
        else:
            manifest = {"name": config.name, "fingerprint": fingerprint,
                        "per_config": per_config}
        manifest["config"] = {**config.as_dict(), "per_config": manifest["per_config"]}
        manifest["configurations"] = [
            {"index": c.index, "gas_model": c.gas.name, "interaction": c.interaction,
             "size": c.size} for c in config.configurations()]
        store.write_manifest(manifest)
        store.clean_temporaries()
        done = store.completed()
        total = len(config.configurations()) * per_config
        already = sum(len({i for i in s if i < per_config}) for s in done.values())
        missing = total - already
        size = batch_size or config.batch_size or auto_batch_size(missing, workers)
        batches = plan_batches(config, per_config, done, size)
        if stop_after_batches is not None:
            batches = batches[:stop_after_batches]
        executor = ("dask" if scheduler else "processes" if workers > 1 else "serial")
        bar = tqdm(total=total, initial=already, unit="meteoroid", disable=not progress,
                   desc=config.name, dynamic_ncols=True, smoothing=0.05, file=sys.stderr)
        simulated = 0

        def on_done(batch, rows):
            nonlocal simulated
            store.write_batch(batch, rows)
            simulated += len(rows)
            bar.update(len(rows))

        try:
            if not batches:
                pass
            elif scheduler:
                _execute_dask(config, batches, scheduler, on_done)
            elif workers > 1:
                _execute_processes(config, batches, workers, on_done)
            else:
                _execute_serial(config, batches, on_done)
        finally:
            bar.close()
        run = CampaignRun(Path(out_dir), total, already, simulated, len(batches),
                          time.perf_counter() - started, executor)
    if report and already + simulated >= total:
        from .report import write_report
        run.report = write_report(out_dir)
    return run
