"""Scene files: TOML (stdlib ``tomllib``), every value with its unit and its source.

A scene file has a ``[scene]`` table of plain metadata (name, kind, description, paper,
run_time, fields, geometry, figures) and one table per group of parameters, each
parameter an inline table ``{value = ..., unit = "...", source = "..."}``:

    [time]
    dt = {value = 0.1, unit = "s", source = "Table resnorms caption: a typical increment"}

``source`` is a paper label, a register entry (``R60``) or ``"choice: why"``. An optional
``[quick]`` table maps ``"group.key"`` to the plain values of the quick form. The kind of
the scene (``scene.kind``) names the specification the file is held against
(:data:`SPECS`, filled by the kinds' modules): a missing or unknown group or key, a wrong
unit, type or value is a :class:`SceneFileError` naming the file, the key and what was
expected, raised before any computation.

``resolve(path, quick=..., overrides=...)`` returns a :class:`Scene`: the values with their
units and sources, overrides (``--set group.key=value``) recorded with the source
``"--set"``, the quick form's with ``"quick form"``.
"""

from __future__ import annotations

import hashlib
import json
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

SCENE_KEYS = {"name": str, "kind": str, "description": str, "paper": str, "run_time": str,
              "fields": list, "geometry": str, "figures": list, "readings": list}
FIELDS = ("mechanics", "fluid", "solute", "collagen")


class SceneFileError(ValueError):
    """A scene file (or an override) that does not meet its kind's specification."""


@dataclass(frozen=True)
class Param:
    """The specification of one parameter: its type (float, int, bool, str, or a list of
    one of them: ``"list[float]"`` ...), its unit ("1" for a pure number, "-" for a
    name), the allowed values (``choices``) and bounds."""

    type: str
    unit: str
    choices: tuple | None = None
    minimum: float | None = None
    exclusive_minimum: float | None = None
    help: str = ""

    def check(self, where: str, value: Any) -> Any:
        base = self.type[5:-1] if self.type.startswith("list[") else self.type
        items = value if self.type.startswith("list[") else [value]
        if self.type.startswith("list[") and not isinstance(value, list):
            raise SceneFileError(f"{where}: expected a list of {base}, got {value!r}")
        out = []
        for v in items:
            if base == "float" and isinstance(v, int) and not isinstance(v, bool):
                v = float(v)
            ok = {"float": isinstance(v, float), "int": isinstance(v, int)
                  and not isinstance(v, bool), "bool": isinstance(v, bool),
                  "str": isinstance(v, str)}[base]
            if not ok:
                raise SceneFileError(f"{where}: expected {self.type}, got {value!r}")
            if self.choices is not None and v not in self.choices:
                raise SceneFileError(f"{where}: expected one of {list(self.choices)}, got {v!r}")
            if base in ("float", "int"):
                if v != v or v in (float("inf"), float("-inf")):
                    raise SceneFileError(f"{where}: expected a finite number, got {v!r}")
                if self.minimum is not None and v < self.minimum:
                    raise SceneFileError(f"{where}: expected >= {self.minimum}, got {v!r}")
                if self.exclusive_minimum is not None and v <= self.exclusive_minimum:
                    raise SceneFileError(f"{where}: expected > {self.exclusive_minimum}, "
                                         f"got {v!r}")
            out.append(v)
        return out if self.type.startswith("list[") else out[0]


SPECS: dict[str, dict[str, dict[str, Param]]] = {}
"""kind -> group -> key -> Param; each kind module registers its specification here."""


@dataclass
class Scene:
    """A resolved scene: metadata, and group -> key -> {"value", "unit", "source"}."""

    path: str
    meta: dict
    params: dict
    quick: bool = False
    overrides: dict = field(default_factory=dict)

    @property
    def name(self) -> str:
        return self.meta["name"]

    @property
    def kind(self) -> str:
        return self.meta["kind"]

    def value(self, group: str, key: str):
        return self.params[group][key]["value"]

    def values(self, group: str) -> dict:
        return {k: v["value"] for k, v in self.params[group].items()}

    def as_dict(self) -> dict:
        return {"file": self.path, "scene": self.meta, "parameters": self.params,
                "quick": self.quick, "overrides": self.overrides}

    def digest(self) -> str:
        """A hash of what determines the numbers (the parameters and the kind), for
        matching a checkpoint to the scene it belongs to."""
        blob = json.dumps({"kind": self.kind, "fields": self.meta.get("fields"),
                           "p": {g: {k: v["value"] for k, v in kv.items()}
                                 for g, kv in self.params.items()}}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]


def parse_override(text: str) -> tuple[str, Any]:
    """``"group.key=value"`` -> ("group.key", value), the value read as TOML (a bare word
    that is not TOML is a string)."""
    if "=" not in text:
        raise SceneFileError(f"--set {text!r}: expected group.key=value")
    key, raw = (s.strip() for s in text.split("=", 1))
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return key, value


def _split_key(where: str, dotted: str) -> tuple[str, str]:
    parts = dotted.split(".")
    if len(parts) != 2 or not all(parts):
        raise SceneFileError(f"{where}: expected a key of the form group.key, got {dotted!r}")
    return parts[0], parts[1]


def resolve(path: str | Path, *, quick: bool = False,
            overrides: dict[str, Any] | None = None) -> Scene:
    """Read, validate and resolve a scene file (module docstring)."""
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise SceneFileError(f"{path}: no such scene file") from None
    except tomllib.TOMLDecodeError as exc:
        raise SceneFileError(f"{path}: not valid TOML: {exc}") from None
    f = str(path)
    meta = raw.get("scene")
    if not isinstance(meta, dict):
        raise SceneFileError(f"{f}: missing table [scene]")
    for k, v in meta.items():
        if k not in SCENE_KEYS:
            raise SceneFileError(f"{f}: [scene] unknown key {k!r}; expected one of "
                                 f"{sorted(SCENE_KEYS)}")
        if not isinstance(v, SCENE_KEYS[k]):
            raise SceneFileError(f"{f}: [scene] {k}: expected a {SCENE_KEYS[k].__name__}, "
                                 f"got {v!r}")
    for k in ("name", "kind", "description", "fields"):
        if k not in meta:
            raise SceneFileError(f"{f}: [scene] missing key {k!r}")
    bad = [x for x in meta["fields"] if x not in FIELDS]
    if bad:
        raise SceneFileError(f"{f}: [scene] fields: unknown {bad}; expected some of "
                             f"{list(FIELDS)}")
    if meta["kind"] not in SPECS:
        raise SceneFileError(f"{f}: [scene] kind: expected one of {sorted(SPECS)}, "
                             f"got {meta['kind']!r}")
    spec = SPECS[meta["kind"]]
    params: dict = {}
    for group, table in raw.items():
        if group in ("scene", "quick"):
            continue
        if group not in spec:
            raise SceneFileError(f"{f}: unknown table [{group}]; a {meta['kind']!r} scene "
                                 f"has [{'], ['.join(spec)}] (and [scene], [quick])")
        if not isinstance(table, dict):
            raise SceneFileError(f"{f}: [{group}] must be a table")
        for key, entry in table.items():
            where = f"{f}: {group}.{key}"
            if key not in spec[group]:
                raise SceneFileError(f"{where}: unknown key; [{group}] has "
                                     f"{sorted(spec[group])}")
            p = spec[group][key]
            if not isinstance(entry, dict) or set(entry) != {"value", "unit", "source"}:
                raise SceneFileError(f"{where}: expected {{value = ..., unit = "
                                     f"\"{p.unit}\", source = \"...\"}}, got {entry!r}")
            if entry["unit"] != p.unit:
                raise SceneFileError(f"{where}: unit {entry['unit']!r}, expected {p.unit!r}")
            if not isinstance(entry["source"], str) or not entry["source"].strip():
                raise SceneFileError(f"{where}: source must name a paper label, a register "
                                     f"entry or 'choice: why'")
            params.setdefault(group, {})[key] = {"value": p.check(where, entry["value"]),
                                                 "unit": p.unit, "source": entry["source"]}
    for group, keys in spec.items():
        for key in keys:
            if key not in params.get(group, {}):
                raise SceneFileError(f"{f}: missing {group}.{key} ({keys[key].unit}"
                                     f"{', ' + keys[key].help if keys[key].help else ''})")
    scene = Scene(str(path), dict(meta), params, quick=quick)
    changes: list[tuple[str, Any, str]] = []
    if quick:
        q = raw.get("quick", {})
        if not isinstance(q, dict):
            raise SceneFileError(f"{f}: [quick] must be a table of group.key = value")
        changes += [(k, v, "quick form") for k, v in q.items()]
    changes += [(k, v, "--set") for k, v in (overrides or {}).items()]
    for dotted, v, source in changes:
        where = f"{f}: {source} {dotted}"
        group, key = _split_key(where, dotted)
        if group not in spec or key not in spec[group]:
            raise SceneFileError(f"{where}: unknown key; the {meta['kind']!r} scene has "
                                 + ", ".join(f"{g}.{k}" for g in spec for k in spec[g]))
        entry = scene.params[group][key]
        entry["value"] = spec[group][key].check(where, v)
        entry["source"] = f"{source} (file: {entry['source']})"
        if source == "--set":
            scene.overrides[dotted] = entry["value"]
    check = KIND_CHECKS.get(meta["kind"])
    if check is not None:
        check(scene)
    return scene


KIND_CHECKS: dict = {}
"""kind -> function(scene) raising SceneFileError for combinations a kind refuses."""

KINDS: dict = {}
"""kind -> class(scene) that builds, observes and reports the scene (``runner``'s
protocol: ``problem``, ``solver``, ``options``, ``initial_state()``, ``times()``,
``observe(x, t, ctx, rec)``, ``fields(x)``, ``UNITS``, ``mesh_record()``,
``headline(fields_at, history)``, ``figures(out_dir, fields_at, history, caption)``)."""


def register_kind(name: str, spec: dict, cls, check=None) -> None:
    """Register a scene kind: its parameter specification, its class, its cross-checks."""
    SPECS[name] = spec
    KINDS[name] = cls
    if check is not None:
        KIND_CHECKS[name] = check


