"""Campaign files: read a YAML mapping, validate every value, build a CampaignConfig.

`load_config(path)` reads a campaign file (see config/table1.yaml);
`parse_config(mapping)` validates one already read; `config_from_dict` reads
back the normalised configuration stored in a folder's campaign.json. Every
bad value raises CampaignError (a ValueError) naming the file and the key.
The physics owns the validation of its own concepts (`drag.check_interaction`,
`gas.check_gas_model`, `IntegratorSettings.from_overrides`); this module
only says where in the file the value came from.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

from .config import DEFAULT_PER_CONFIG, ID_STRIDE, CampaignConfig, GasSpec
from .errors import CampaignError

# the keys of a campaign file; anything else is refused (typos must not pass)
TOP_LEVEL_KEYS = ("name", "description", "seed", "per_config", "comet", "meteoroid",
                  "gas_models", "interactions", "sizes", "shapes", "shadowing",
                  "release_measure", "integrator", "statistics", "batch_size", "reference", "table_cache")
COMET_KEYS = ("preset", "name", "radius", "mass", "perihelion_au", "semi_major_axis_au")


def _fail(source, where, message):
    raise CampaignError(f"{source}: {where}: {message}")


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


def _mapping(source, where, raw, keys, what=None):
    """raw.get(where) as a mapping with only `keys` ({} when absent)."""
    value = raw.get(where, {}) or {}
    if not isinstance(value, dict) or sorted(set(value) - set(keys)):
        _fail(source, where, f"must be a mapping with the key{'s' if len(keys) > 1 else ''} "
                             f"{what or ', '.join(keys)}, got {value!r}")
    return value


# --- the sections of a campaign file --------------------------------------------------

def _identity(raw, source):
    name = raw.get("name") or Path(source).stem
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9_.+-]+", name):
        _fail(source, "name", f"must be a word of letters, digits and _.+-, got {name!r}")
    seed = _number(source, "seed", raw.get("seed", 0), low=0, integer=True, strict_low=False)
    per_config = _number(source, "per_config", raw.get("per_config", DEFAULT_PER_CONFIG),
                         low=0, high=ID_STRIDE - 1, integer=True)
    description = raw.get("description", "") or ""
    if not isinstance(description, str):
        _fail(source, "description", f"must be text, got {description!r}")
    return {"name": name, "seed": seed, "per_config": per_config,
            "description": description.strip()}


def _comet(raw, source):
    """`comet:` a preset name (physics.comet.COMET_PRESETS), or a mapping of
    the fields, with `preset` (default encke) for the fields not given."""
    from meteorot_ros.physics.comet import COMET_PRESETS, comet_from_spec
    comet_raw = raw.get("comet", {}) or {}
    if isinstance(comet_raw, str):
        comet_raw = {"preset": comet_raw}
    if not isinstance(comet_raw, dict):
        _fail(source, "comet", f"must be a preset ({', '.join(COMET_PRESETS)}) or a mapping "
                               f"of {', '.join(COMET_KEYS)}")
    bad = sorted(set(comet_raw) - set(COMET_KEYS))
    if bad:
        _fail(source, f"comet.{bad[0]}", f"unknown key (allowed: {', '.join(COMET_KEYS)})")
    values = {key: _number(source, f"comet.{key}", comet_raw[key], low=0.0)
              for key in COMET_KEYS[2:] if key in comet_raw}
    preset = comet_raw.get("preset", "encke")
    aliases = {"2p/encke": "encke", "2p": "encke"}
    try:
        return comet_from_spec(aliases.get(str(preset).lower(), preset),
                               comet_raw.get("name"), **values)
    except ValueError as exc:
        _fail(source, "comet", str(exc))


def _density(raw, source):
    meteoroid = raw.get("meteoroid", {}) or {}
    if not isinstance(meteoroid, dict) or sorted(set(meteoroid) - {"density"}):
        _fail(source, "meteoroid", f"must be a mapping with the key density, got {meteoroid!r}")
    return _number(source, "meteoroid.density", meteoroid.get("density", 1600.0), low=0.0)


def _gas_spec(item, source, where):
    from meteorot_ros.physics.gas import check_gas_model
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
        check_gas_model(spec.name, dict(spec.overrides))
    except ValueError as exc:
        _fail(source, where, str(exc))
    return spec


def _gas_models(raw, source):
    gases = []
    for k, item in enumerate(_list(source, "gas_models", raw.get("gas_models"))):
        spec = _gas_spec(item, source, f"gas_models[{k}]")
        if spec in gases:
            _fail(source, f"gas_models[{k}]", f"{spec.label} is listed twice")
        gases.append(spec)
    if len(set(g.name for g in gases)) != len(gases):
        _fail(source, "gas_models", f"each model name may appear once (statistics are keyed "
                                    f"by name), got {[g.label for g in gases]}")
    return tuple(gases)


def _interactions(raw, source):
    from meteorot_ros.physics.drag import check_interaction
    interactions = []
    for k, item in enumerate(_list(source, "interactions", raw.get("interactions"))):
        try:
            check_interaction(item)
        except ValueError as exc:
            _fail(source, f"interactions[{k}]", str(exc))
        if item in interactions:
            _fail(source, f"interactions[{k}]", f"{item!r} is listed twice")
        interactions.append(item)
    return tuple(interactions)


def _sizes(raw, source):
    sizes = []
    for k, item in enumerate(_list(source, "sizes", raw.get("sizes"))):
        value = _number(source, f"sizes[{k}]", item, low=0.0, high=10.0)
        if value in sizes:
            _fail(source, f"sizes[{k}]", f"{value!r} is listed twice")
        sizes.append(value)
    return tuple(sizes)


def _shapes(raw, source, base_dir):
    shapes = _mapping(source, "shapes", raw, ("sets", "directory"))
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
    return {"shape_sets": tuple(sets), "shapes_directory": directory}


def _physics_switches(raw, source):
    from meteorot_ros.physics.ejection import IntegratorSettings
    from .orbit import DEFAULT_RELEASE_MEASURE, check_release_measure
    shadowing = raw.get("shadowing", True)
    if not isinstance(shadowing, bool):
        _fail(source, "shadowing", f"must be true or false, got {shadowing!r}")
    measure = raw.get("release_measure", DEFAULT_RELEASE_MEASURE)
    try:
        check_release_measure(measure)
    except ValueError as exc:
        _fail(source, "release_measure", str(exc))
    integrator = raw.get("integrator", {}) or {}
    if not isinstance(integrator, dict):
        _fail(source, "integrator", f"must be a mapping, got {integrator!r}")
    try:
        IntegratorSettings.from_overrides(integrator)
    except (ValueError, TypeError) as exc:
        _fail(source, "integrator", str(exc))
    return {"shadowing": shadowing, "release_measure": measure,
            "integrator": tuple(sorted(integrator.items()))}


def _running(raw, source):
    stats = _mapping(source, "statistics", raw, ("bootstrap", "seed"))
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
    return {"n_bootstrap": n_boot, "bootstrap_seed": boot_seed, "batch_size": batch,
            "reference": reference, "table_cache": cache}


# --- entry points -------------------------------------------------------------------------

def parse_config(raw: dict, source: str = "<campaign>", base_dir: Path | None = None
                 ) -> CampaignConfig:
    """Validate a campaign mapping (as read from YAML); CampaignError naming a bad value."""
    if not isinstance(raw, dict):
        raise CampaignError(f"{source}: a campaign file must be a mapping, got "
                            f"{type(raw).__name__}")
    unknown = sorted(set(raw) - set(TOP_LEVEL_KEYS))
    if unknown:
        _fail(source, unknown[0], f"unknown key (allowed: {', '.join(TOP_LEVEL_KEYS)})")
    identity = _identity(raw, source)
    comet = _comet(raw, source)
    density = _density(raw, source)
    gases = _gas_models(raw, source)
    interactions = _interactions(raw, source)
    sizes = _sizes(raw, source)
    shapes = _shapes(raw, source, base_dir)
    switches = _physics_switches(raw, source)
    running = _running(raw, source)
    return CampaignConfig(
        **identity, comet=comet, density=density, gas_models=gases,
        interactions=interactions, sizes=sizes, **shapes, **switches, **running,
        source=str(source))


def load_config(path) -> CampaignConfig:
    """Read and validate a campaign YAML file."""
    import yaml
    path = Path(path)
    if not path.is_file():
        raise CampaignError(f"campaign file {path}: no such file")
    try:
        raw = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise CampaignError(f"campaign file {path}: not valid YAML ({exc})") from None
    return parse_config(raw, str(path), base_dir=path.resolve().parent)


def config_from_dict(data: dict) -> CampaignConfig:
    """Inverse of `CampaignConfig.as_dict` (used on campaign.json)."""
    return parse_config(dict(data), data.get("name", "<campaign.json>"))
