"""ROS 2 message definitions, ROS-free: .msg text, dependencies, RIHS01 hashes.

Reads the ``.msg`` files that ament packages install under
``<prefix>/share/<pkg>/msg/<Type>.msg`` (prefixes from ``AMENT_PREFIX_PATH``,
then ``sys.prefix``) and builds what an MCAP bag needs for a type:

- ``message_definition(msgtype)``: the rosbag2 ``ros2msg`` schema text -- the
  type's .msg text verbatim, then each dependency once, depth first in field
  order, each preceded by a line of 80 ``=`` and a line ``MSG: pkg/Type``.
- ``type_hash(msgtype)``: the RIHS01 type description hash (what rclpy's
  ``get_publishers_info_by_topic()`` reports).  Taken from the
  ``<Type>.json`` type description that rosidl installs beside the .msg file
  when present, otherwise computed from the .msg files (same algorithm as
  rosidl_generator_type_description: sha256 of a fixed JSON rendering of the
  type description without default values).

A type that no prefix installs but the project writes itself (``EMBEDDED_MSGS``:
tf2_msgs/msg/TFMessage, which is not on PyPI) is read from its .msg text held
here, so its schema and hash come out exactly as for an installed one.

Type names are accepted as ``pkg/msg/Type`` or ``pkg/Type``.  Never imports
rclpy.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import sys
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

__all__ = [
    "DEFINITION_SEPARATOR",
    "EMBEDDED_MSGS",
    "MessageDefinitionError",
    "MsgField",
    "MsgSpec",
    "PRIMITIVE_TYPES",
    "ament_prefixes",
    "compute_type_hash",
    "dependencies",
    "find_msg_file",
    "load_spec",
    "message_definition",
    "normalize_msgtype",
    "parse_msg",
    "short_msgtype",
    "type_description",
    "type_hash",
]

DEFINITION_SEPARATOR = "=" * 80

# .msg texts of the types the project writes without their package installed
# (ros2/geometry2, tf2_msgs/msg/TFMessage.msg); used only when no prefix has it
EMBEDDED_MSGS = {
    "tf2_msgs/msg/TFMessage": "geometry_msgs/TransformStamped[] transforms\n",
}

# .msg primitive type -> type_description_interfaces/FieldType id (scalar).
# ROS 2 maps the legacy .msg `char` to uint8 and `byte` to octet.
_PRIMITIVE_IDS = {
    "int8": 2, "uint8": 3, "int16": 4, "uint16": 5, "int32": 6, "uint32": 7,
    "int64": 8, "uint64": 9, "float32": 10, "float64": 11,
    "char": 3, "bool": 15, "byte": 16,
    "string": 17, "wstring": 18,
}
PRIMITIVE_TYPES = frozenset(_PRIMITIVE_IDS)
_NESTED_ID = 1
_BOUNDED_STRING_ID = {"string": 21, "wstring": 22}
_ARRAY_OFFSET, _BOUNDED_SEQ_OFFSET, _SEQ_OFFSET = 48, 96, 144

_NAME = r"[A-Za-z][A-Za-z0-9_]*"
_MSGTYPE_RE = re.compile(rf"^({_NAME})/(?:(msg)/)?({_NAME})$")
_TYPE_RE = re.compile(
    rf"^(?P<base>(?:{_NAME}/)?{_NAME})"
    r"(?:<=(?P<strbound>\d+))?"
    r"(?:\[(?P<array>(?:<=)?\d*)\])?$")


class MessageDefinitionError(ValueError):
    """A message type cannot be found or its .msg text cannot be parsed."""


@dataclass(frozen=True)
class MsgField:
    """One field of a .msg: ``base`` is a primitive name or ``pkg/msg/Type``."""

    name: str
    base: str
    string_bound: int = 0      # string<=N
    array: str | None = None   # None: scalar; "": unbounded; "N": fixed; "<=N": bounded

    @property
    def is_nested(self) -> bool:
        return self.base not in PRIMITIVE_TYPES


@dataclass(frozen=True)
class MsgSpec:
    msgtype: str               # pkg/msg/Type
    text: str                  # the .msg file, verbatim
    fields: tuple[MsgField, ...]
    constants: tuple[tuple[str, str, str], ...]  # (type, NAME, value)

    @property
    def nested_types(self) -> tuple[str, ...]:
        """Nested types of the fields, in field order, each once."""
        seen: dict[str, None] = {}
        for field in self.fields:
            if field.is_nested:
                seen.setdefault(field.base)
        return tuple(seen)


def normalize_msgtype(msgtype: str) -> str:
    """'pkg/Type' or 'pkg/msg/Type' -> 'pkg/msg/Type'; ValueError otherwise."""
    match = _MSGTYPE_RE.match(str(msgtype).strip())
    if not match:
        raise MessageDefinitionError(
            f"message type {msgtype!r} is not of the form 'pkg/msg/Type' or 'pkg/Type'")
    return f"{match.group(1)}/msg/{match.group(3)}"


def short_msgtype(msgtype: str) -> str:
    """'pkg/msg/Type' -> 'pkg/Type' (the name used after 'MSG: ')."""
    pkg, _, name = normalize_msgtype(msgtype).split("/")
    return f"{pkg}/{name}"


def ament_prefixes() -> tuple[Path, ...]:
    """Install prefixes to search: those of AMENT_PREFIX_PATH in order, then
    sys.prefix (where the PyPI ROS wheels put share/) if not listed."""
    env = os.environ.get("AMENT_PREFIX_PATH", "")
    prefixes = [Path(p) for p in env.split(os.pathsep) if p]
    if Path(sys.prefix) not in prefixes:
        prefixes.append(Path(sys.prefix))
    return tuple(prefixes)


def _prefixes(prefixes) -> tuple[Path, ...]:
    return ament_prefixes() if prefixes is None else tuple(Path(p) for p in prefixes)


def find_msg_file(msgtype: str, prefixes=None, suffix: str = ".msg") -> Path:
    """The installed ``share/<pkg>/msg/<Type><suffix>`` of a type."""
    pkg, _, name = normalize_msgtype(msgtype).split("/")
    searched = _prefixes(prefixes)
    for prefix in searched:
        candidate = prefix / "share" / pkg / "msg" / f"{name}{suffix}"
        if candidate.is_file():
            return candidate
    raise MessageDefinitionError(
        f"no {pkg}/msg/{name}{suffix} under the share folders of "
        f"{[str(p) for p in searched]} (set AMENT_PREFIX_PATH to the install prefix)")


def _resolve_base(base: str, package: str) -> str:
    if base in PRIMITIVE_TYPES:
        return base
    if base == "Header":
        return "std_msgs/msg/Header"
    if "/" not in base:
        return f"{package}/msg/{base}"
    return normalize_msgtype(base)


def parse_msg(text: str, msgtype: str) -> MsgSpec:
    """Parse .msg text of ``msgtype`` (its package resolves short names)."""
    msgtype = normalize_msgtype(msgtype)
    package = msgtype.split("/")[0]
    fields: list[MsgField] = []
    constants: list[tuple[str, str, str]] = []
    for lineno, raw in enumerate(text.replace("\t", " ").splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        type_string, _, rest = line.partition(" ")
        rest = rest.strip()
        if not rest:
            raise MessageDefinitionError(
                f"{msgtype} line {lineno}: {raw.strip()!r} has a type but no name")
        match = _TYPE_RE.match(type_string)
        if not match:
            raise MessageDefinitionError(
                f"{msgtype} line {lineno}: cannot parse the type {type_string!r}")
        base = _resolve_base(match.group("base"), package)
        if "=" in rest:
            name, _, value = rest.partition("=")
            constants.append((type_string, name.strip(), value.strip()))
            continue
        name = rest.split(" ", 1)[0]
        strbound = match.group("strbound")
        if strbound is not None and base not in ("string", "wstring"):
            raise MessageDefinitionError(
                f"{msgtype} line {lineno}: only strings take a bound, not {type_string!r}")
        fields.append(MsgField(name=name, base=base,
                               string_bound=int(strbound) if strbound else 0,
                               array=match.group("array")))
    return MsgSpec(msgtype=msgtype, text=text, fields=tuple(fields),
                   constants=tuple(constants))


@lru_cache(maxsize=512)
def _load_spec_cached(msgtype: str, prefixes: tuple[Path, ...]) -> MsgSpec:
    try:
        path = find_msg_file(msgtype, prefixes)
    except MessageDefinitionError:
        if msgtype in EMBEDDED_MSGS:
            return parse_msg(EMBEDDED_MSGS[msgtype], msgtype)
        raise
    return parse_msg(path.read_text(encoding="utf-8"), msgtype)


def load_spec(msgtype: str, prefixes=None) -> MsgSpec:
    """The parsed installed .msg of a type."""
    return _load_spec_cached(normalize_msgtype(msgtype), _prefixes(prefixes))


def dependencies(msgtype: str, prefixes=None) -> tuple[str, ...]:
    """Every nested type a type needs, once, depth first in field order."""
    prefixes = _prefixes(prefixes)
    root = normalize_msgtype(msgtype)
    order: list[str] = []
    seen = {root}

    def visit(current: str, depth: int) -> None:
        if depth > 64:
            raise MessageDefinitionError(f"{root}: nesting deeper than 64 types")
        for dep in load_spec(current, prefixes).nested_types:
            if dep not in seen:
                seen.add(dep)
                order.append(dep)
                visit(dep, depth + 1)

    visit(root, 0)
    return tuple(order)


def message_definition(msgtype: str, prefixes=None) -> str:
    """The full ``ros2msg`` definition text of a type, as rosbag2 stores it."""
    prefixes = _prefixes(prefixes)
    root = normalize_msgtype(msgtype)
    parts = [load_spec(root, prefixes).text]
    for dep in dependencies(root, prefixes):
        parts.append(f"\n{DEFINITION_SEPARATOR}\nMSG: {short_msgtype(dep)}\n")
        parts.append(load_spec(dep, prefixes).text)
    return "".join(parts)


# ---------------------------------------------------------------- type hashes

def _field_type(field: MsgField) -> dict:
    if field.is_nested:
        type_id, nested = _NESTED_ID, field.base
    elif field.string_bound:
        type_id, nested = _BOUNDED_STRING_ID[field.base], ""
    else:
        type_id, nested = _PRIMITIVE_IDS[field.base], ""
    capacity = 0
    if field.array is not None:
        if field.array == "":
            type_id += _SEQ_OFFSET
        elif field.array.startswith("<="):
            type_id += _BOUNDED_SEQ_OFFSET
            capacity = int(field.array[2:])
        else:
            type_id += _ARRAY_OFFSET
            capacity = int(field.array)
    return {"type_id": type_id, "capacity": capacity,
            "string_capacity": field.string_bound, "nested_type_name": nested}


def _individual_description(spec: MsgSpec) -> dict:
    fields = [{"name": f.name, "type": _field_type(f)} for f in spec.fields]
    if not fields:
        # rosidl gives an empty message one placeholder field
        fields = [{"name": "structure_needs_at_least_one_member",
                   "type": {"type_id": _PRIMITIVE_IDS["uint8"], "capacity": 0,
                            "string_capacity": 0, "nested_type_name": ""}}]
    return {"type_name": spec.msgtype, "fields": fields}


def type_description(msgtype: str, prefixes=None) -> dict:
    """The type description (without default values) built from .msg files:
    {'type_description': {...}, 'referenced_type_descriptions': [sorted]}."""
    prefixes = _prefixes(prefixes)
    root = normalize_msgtype(msgtype)
    referenced = [_individual_description(load_spec(dep, prefixes))
                  for dep in dependencies(root, prefixes)]
    referenced.sort(key=lambda d: d["type_name"])
    return {"type_description": _individual_description(load_spec(root, prefixes)),
            "referenced_type_descriptions": referenced}


def _strip_defaults(description: dict) -> dict:
    return {"type_name": description["type_name"],
            "fields": [{"name": f["name"],
                        "type": {k: f["type"][k] for k in
                                 ("type_id", "capacity", "string_capacity",
                                  "nested_type_name")}}
                       for f in description["fields"]]}


def compute_type_hash(description: dict) -> str:
    """RIHS01 hash of a type description dict (as in type_description() or
    the 'type_description_msg' of an installed <Type>.json)."""
    hashable = {
        "type_description": _strip_defaults(description["type_description"]),
        "referenced_type_descriptions": sorted(
            (_strip_defaults(d) for d in description["referenced_type_descriptions"]),
            key=lambda d: d["type_name"]),
    }
    text = json.dumps(hashable, ensure_ascii=True, indent=None,
                      separators=(", ", ": "), sort_keys=False, allow_nan=False)
    return "RIHS01_" + hashlib.sha256(text.encode("utf-8")).hexdigest()


def _installed_hash(msgtype: str, prefixes: tuple[Path, ...]) -> str | None:
    try:
        path = find_msg_file(msgtype, prefixes, suffix=".json")
    except MessageDefinitionError:
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        for entry in data.get("type_hashes", []):
            if entry.get("type_name") == msgtype:
                return str(entry["hash_string"])
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None
    return None


@lru_cache(maxsize=512)
def _type_hash_cached(msgtype: str, prefixes: tuple[Path, ...]) -> str:
    installed = _installed_hash(msgtype, prefixes)
    if installed:
        return installed
    return compute_type_hash(type_description(msgtype, prefixes))


def type_hash(msgtype: str, prefixes=None) -> str:
    """RIHS01 hash of an installed type (installed .json first, else computed)."""
    return _type_hash_cached(normalize_msgtype(msgtype), _prefixes(prefixes))
