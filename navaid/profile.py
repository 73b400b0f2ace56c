"""Device profiles: YAML files that choose and configure a pipeline's plugins.

Format::

    name: helmet-prosthesis
    extends: base.yaml          # optional, relative to this file
    sensor: {plugin: openni2, uri: any}
    estimators: [{plugin: dense-odometry}]
    scene: [{plugin: manhattan-floor}, {plugin: free-space}]
    outputs: [{plugin: phosphene, phosphenes: 1862}]
    run: {mode: realtime}

The schema is a pydantic model built at run time from the registered plugins' ``Config`` models
(a discriminated union on ``plugin`` per kind). Every problem becomes one line
``file:line:col: message`` with the valid choices and a did-you-mean; :class:`ProfileError`
carries them all (the CLI exits with code 2).

``extends`` merges mappings key by key (the child wins) and replaces lists and scalars whole; a
plugin entry whose ``plugin`` differs from the base's replaces it whole.
``--set KEY=VALUE`` overrides (``scene.1.voxel_size=0.05``) apply after ``extends``; the value is
parsed as YAML.
"""

from __future__ import annotations

import copy
import difflib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal, Union

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, create_model

from .plugin import PluginConfig
from .registry import Registry

__all__ = [
    "Profile",
    "RunSettings",
    "ProfileError",
    "load_profile",
    "profile_from_dict",
    "profile_schema",
    "parse_override",
    "KIND_KEYS",
]

#: Profile key of each plugin kind, and whether it holds a list.
KIND_KEYS: dict[str, tuple[str, bool]] = {
    "sensor": ("sensor", False),
    "estimator": ("estimators", True),
    "scene": ("scene", True),
    "output": ("outputs", True),
}


class RunSettings(BaseModel):
    """How the scheduler runs the pipeline."""

    model_config = ConfigDict(extra="forbid")

    mode: Literal["offline", "realtime"] = Field(
        "offline",
        description="offline: every frame in order, deterministic; realtime: sensor and outputs "
        "on their own threads, keep-last-1 between stages",
    )
    max_frames: int | None = Field(
        None, ge=1, description="stop after this many frames (None: until the sensor ends)"
    )
    rate: float = Field(
        1.0,
        gt=0,
        le=100,
        description="realtime playback speed of recorded sensors, × their capture rate (1 = as "
        "recorded); live devices pace themselves",
    )
    write_state: bool = Field(
        True, description="write state.jsonl (one JSON object per processed frame)"
    )
    in_flight: int = Field(
        2,
        ge=1,
        le=16,
        description="realtime: frames at most between the first processing stage and the outputs "
        "(1: one frame at a time; 2: the estimators work on frame k+1 while the scene plugins "
        "finish frame k; more: more stages overlap, for throughput at the cost of latency)",
    )
    processes: list[str] = Field(
        default_factory=list,
        description="plugins (by name, as in report.json: `gmm-recognizer`, `free-space#2`) that "
        "run in a child process of their own, so that their Python code does not compete with the "
        "other stages for the interpreter lock; a sensor there also reads the next frame while "
        "the pipeline works on the current one",
    )


class Profile(BaseModel):
    """A validated profile: plugin configs are instances of each plugin's ``Config`` with a
    ``plugin`` field naming it."""

    model_config = ConfigDict(extra="forbid", arbitrary_types_allowed=True)

    name: str = Field(description="profile name (shown in reports)")
    description: str = Field("", description="what the profile is for")
    sensor: Any
    estimators: list[Any] = Field(default_factory=list)
    scene: list[Any] = Field(default_factory=list)
    outputs: list[Any] = Field(default_factory=list)
    run: RunSettings = Field(default_factory=RunSettings)
    source: str = Field("<dict>", exclude=True, description="file it was loaded from")

    def plugin_configs(self) -> list[tuple[str, PluginConfig]]:
        """(kind, config) of every plugin in pipeline order."""
        out: list[tuple[str, PluginConfig]] = [("sensor", self.sensor)]
        out += [("estimator", c) for c in self.estimators]
        out += [("scene", c) for c in self.scene]
        out += [("output", c) for c in self.outputs]
        return out

    def to_dict(self) -> dict[str, Any]:
        """The resolved profile as plain data (what ``navaid profile show`` prints)."""
        def dump(c: Any) -> dict[str, Any]:
            return c.model_dump(mode="json")

        return {
            "name": self.name,
            "description": self.description,
            "sensor": dump(self.sensor),
            "estimators": [dump(c) for c in self.estimators],
            "scene": [dump(c) for c in self.scene],
            "outputs": [dump(c) for c in self.outputs],
            "run": self.run.model_dump(mode="json"),
        }


@dataclass
class ProfileError(Exception):
    """One or more problems in a profile, each a line ``file:line:col: message``."""

    problems: list[str] = field(default_factory=list)

    def __str__(self) -> str:
        return "\n".join(self.problems)


# -- YAML with positions ---------------------------------------------------------------------

Location = tuple[str, int, int]  # file, 1-based line, 1-based column
Path_ = tuple[Any, ...]


def _node_to_data(node: yaml.Node, file: str, here: Path_, where: dict[Path_, Location]) -> Any:
    """Turn a composed YAML node into plain data, recording each key's and item's position."""
    where[here] = (file, node.start_mark.line + 1, node.start_mark.column + 1)
    if isinstance(node, yaml.MappingNode):
        out: dict[Any, Any] = {}
        for key_node, value_node in node.value:
            if not isinstance(key_node, yaml.ScalarNode):
                line, col = key_node.start_mark.line + 1, key_node.start_mark.column + 1
                raise ProfileError([f"{file}:{line}:{col}: keys are plain names, not lists or mappings"])
            key = key_node.value
            child = here + (key,)
            out[key] = _node_to_data(value_node, file, child, where)
            # point key errors at the key itself
            where[child + ("<key>",)] = (file, key_node.start_mark.line + 1, key_node.start_mark.column + 1)
        return out
    if isinstance(node, yaml.SequenceNode):
        return [
            _node_to_data(item, file, here + (i,), where) for i, item in enumerate(node.value)
        ]
    return _scalar(node)


def _scalar(node: yaml.Node) -> Any:
    """The value of a scalar node, resolved as ``yaml.safe_load`` would."""
    loader = yaml.SafeLoader("")
    try:
        return loader.construct_document(node)
    finally:
        loader.dispose()


def _yaml_problem(file: str, exc: yaml.YAMLError) -> str:
    """One line ``file:line:col: invalid YAML: problem`` for a PyYAML error."""
    mark = getattr(exc, "problem_mark", None)
    pos = f":{mark.line + 1}:{mark.column + 1}" if mark is not None else ""
    problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
    return f"{file}{pos}: invalid YAML: {problem}"


def _read_yaml(path: Path, where: dict[Path_, Location]) -> dict[str, Any]:
    file = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ProfileError([f"{file}: no such profile file"]) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ProfileError([f"{file}: cannot read the profile: {exc}"]) from None
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError as exc:
        raise ProfileError([_yaml_problem(file, exc)]) from None
    except RecursionError:
        raise ProfileError([f"{file}: invalid YAML: nested too deeply"]) from None
    if node is None:
        raise ProfileError([f"{file}:1:1: the profile is empty"])
    try:
        data = _node_to_data(node, file, (), where)
    except yaml.YAMLError as exc:
        raise ProfileError([_yaml_problem(file, exc)]) from None
    except RecursionError:
        raise ProfileError([f"{file}: invalid YAML: nested too deeply"]) from None
    if not isinstance(data, dict):
        raise ProfileError([f"{file}:1:1: a profile is a mapping (name:, sensor:, ...)"])
    return data


def _merge(base: Any, child: Any, base_where: dict, child_where: dict, here: Path_, where: dict) -> Any:
    """Merge ``child`` over ``base``; positions of the winner are kept in ``where``."""
    same_plugin = not (isinstance(base, dict) and isinstance(child, dict) and "plugin" in child and base.get("plugin") != child["plugin"])
    if isinstance(base, dict) and isinstance(child, dict) and same_plugin:
        out = {}
        for key in list(base) + [k for k in child if k not in base]:
            p = here + (key,)
            if key in child and key in base:
                out[key] = _merge(base[key], child[key], base_where, child_where, p, where)
            elif key in child:
                out[key] = child[key]
                _copy_where(child_where, p, where)
            else:
                out[key] = base[key]
                _copy_where(base_where, p, where)
            for src in (child_where, base_where):
                if p + ("<key>",) in src:
                    where[p + ("<key>",)] = src[p + ("<key>",)]
                    break
        if here in child_where:
            where[here] = child_where[here]
        return out
    _copy_where(child_where, here, where)
    return copy.deepcopy(child)


def _copy_where(src: dict, prefix: Path_, dst: dict) -> None:
    n = len(prefix)
    for k, v in src.items():
        if k[:n] == prefix:
            dst[k] = v


def _load_with_extends(path: Path, where: dict, chain: tuple[Path, ...] = ()) -> dict[str, Any]:
    path = path.resolve() if path.is_absolute() else path
    if any(path.resolve() == p.resolve() for p in chain):
        raise ProfileError([f"{path}: `extends` loops back to itself ({' -> '.join(map(str, chain + (path,)))})"])
    own_where: dict = {}
    data = _read_yaml(path, own_where)
    parent = data.pop("extends", None)
    if parent is None:
        where.update(own_where)
        return data
    if not isinstance(parent, str):
        file, line, col = own_where.get(("extends",), (str(path), 1, 1))
        raise ProfileError([f"{file}:{line}:{col}: `extends` takes a file name relative to this profile"])
    if not (path.parent / parent).is_file():
        file, line, col = own_where.get(("extends",), (str(path), 1, 1))
        raise ProfileError([f"{file}:{line}:{col}: `extends` names {parent!r}, which is not a profile file ({_printable(str(path.parent / parent))})"])
    base_where: dict = {}
    base = _load_with_extends(path.parent / parent, base_where, chain + (path,))
    return _merge(base, data, base_where, own_where, (), where)


def _printable(text: str) -> str:
    """``text`` with newlines and other control characters escaped, for one-line messages."""
    return text if text.isprintable() else text.encode("unicode_escape").decode("ascii")


def parse_override(text: str) -> tuple[list[Any], Any]:
    """``scene.1.voxel_size=0.05`` → (["scene", 1, "voxel_size"], 0.05)."""
    shown = _printable(text)
    if "=" not in text:
        raise ProfileError([f"--set {shown}: expected KEY=VALUE (e.g. scene.1.voxel_size=0.05)"])
    key, _, raw = text.partition("=")
    parts: list[Any] = [int(p) if p.isdecimal() else p for p in key.strip().split(".") if p]
    if not parts:
        raise ProfileError([f"--set {shown}: empty key"])
    try:
        value = yaml.safe_load(raw) if raw.strip() else ""
    except (yaml.YAMLError, RecursionError):
        value = raw
    return parts, value


def _apply_override(data: dict, text: str, where: dict) -> None:
    parts, value = parse_override(text)
    shown = _printable(text)
    node: Any = data
    for i, part in enumerate(parts[:-1]):
        nxt = parts[i + 1]
        if isinstance(node, list):
            if not isinstance(part, int) or part >= len(node):
                raise ProfileError([f"--set {shown}: {'.'.join(map(str, parts[: i + 1]))} is not an item of the list (it has {len(node)})"])
            node = node[part]
        elif isinstance(node, dict):
            if part not in node or not isinstance(node[part], (dict, list)):
                node[part] = [] if isinstance(nxt, int) else {}
            node = node[part]
        else:
            raise ProfileError([f"--set {shown}: {'.'.join(map(str, parts[:i]))} is not a mapping or list"])
    last = parts[-1]
    if isinstance(node, list):
        if not isinstance(last, int) or last > len(node):
            raise ProfileError([f"--set {shown}: index {last} is out of range (the list has {len(node)})"])
        if last == len(node):
            node.append(value)
        else:
            node[last] = value
    elif isinstance(node, dict):
        node[last] = value
    else:
        raise ProfileError([f"--set {shown}: cannot set a key inside a scalar"])
    loc = (f"--set {shown}", 0, 0)
    where[tuple(parts)] = loc
    where[tuple(parts) + ("<key>",)] = loc


# -- schema ---------------------------------------------------------------------------------


def _entry_model(name: str, config: type[PluginConfig]) -> type[BaseModel]:
    """The plugin's Config plus the discriminator field ``plugin: Literal[name]``."""
    return create_model(
        f"{config.__qualname__.replace('.', '')}_{name.replace('-', '_')}",
        __base__=config,
        plugin=(Literal[name], Field(description=f"plugin name: {name}")),  # type: ignore[valid-type]
    )


def _kind_union(registry: Registry, kind: str, names: set[str] | None = None) -> Any:
    """The discriminated union of the Configs of ``kind`` (of just ``names`` when given, so only
    the plugins a profile names are imported)."""
    if names is None:
        classes = registry.available(kind)
    else:
        classes = {n: registry.get(n, kind) for n in sorted(names)}
    models = [_entry_model(n, c.Config) for n, c in classes.items()]
    if not models:
        return None
    if len(models) == 1:
        return models[0]
    return Annotated[Union[tuple(models)], Field(discriminator="plugin")]


def _profile_model(registry: Registry, named: dict[str, set[str]] | None = None) -> type[BaseModel]:
    """The profile model over every installed plugin, or over the plugins ``named`` by kind."""
    fields: dict[str, Any] = {}
    pick = (lambda kind: None) if named is None else (lambda kind: named.get(kind, set()))
    sensor = _kind_union(registry, "sensor", pick("sensor"))
    fields["sensor"] = (sensor if sensor is not None else Any, Field(description="the sensor plugin"))
    for kind, (key, _) in KIND_KEYS.items():
        if kind == "sensor":
            continue
        union = _kind_union(registry, kind, pick(kind))
        fields[key] = (list[union] if union is not None else list[Any], Field(default_factory=list, description=f"{kind} plugins, in order"))
    return create_model("ProfileSchema", __base__=Profile, **fields)


def profile_schema(registry: Registry) -> dict[str, Any]:
    """The JSON Schema of profiles for the installed plugins (``navaid profile schema``)."""
    schema = _profile_model(registry).model_json_schema()
    schema.get("properties", {}).pop("source", None)
    return schema


# -- validation -----------------------------------------------------------------------------


def _at(where: dict, path: Path_, key: bool = False) -> str:
    """``file:line:col`` of the deepest known position on ``path``."""
    for n in range(len(path), -1, -1):
        p = tuple(path[:n])
        if key and n == len(path) and p + ("<key>",) in where:
            loc = where[p + ("<key>",)]
            break
        if p in where:
            loc = where[p]
            break
    else:
        return "<profile>"
    file, line, col = loc
    return file if line == 0 else f"{file}:{line}:{col}"


def _did_you_mean(word: str, choices: list[str]) -> str:
    close = difflib.get_close_matches(str(word), choices, n=1, cutoff=0.5)
    hint = f"did you mean {close[0]!r}? " if close else ""
    return f"({hint}valid: {', '.join(choices) if choices else 'none installed'})"


def _named_plugins(data: dict) -> dict[str, set[str]]:
    """The plugin names a (checked) profile uses, by kind."""
    named: dict[str, set[str]] = {}
    for kind, (key, is_list) in KIND_KEYS.items():
        entries = (data.get(key) or []) if is_list else [data.get(key)]
        named[kind] = {str(e["plugin"]) for e in entries if isinstance(e, dict) and "plugin" in e}
    return named


def _check_plugins(data: dict, registry: Registry, where: dict) -> list[str]:
    """Names of plugins: unknown, unavailable or of the wrong kind. One line each.

    Only the named plugins are imported, unless a problem needs the list of valid choices."""
    problems = []
    for kind, (key, is_list) in KIND_KEYS.items():
        if key not in data:
            if kind == "sensor":
                problems.append(f"{_at(where, ())}: the profile has no `sensor:` (every profile needs one)")
            continue
        value = data[key]
        if is_list:
            if value is None:
                data[key] = []
                continue
            if not isinstance(value, list):
                problems.append(f"{_at(where, (key,))}: `{key}` is a list of plugins ([{{plugin: ...}}, ...])")
                continue
            items = [((key, i), v) for i, v in enumerate(value)]
        else:
            items = [((key,), value)]
        def valid(kind: str = kind) -> list[str]:
            return list(registry.available(kind))

        for path, entry in items:
            if not isinstance(entry, dict) or "plugin" not in entry:
                problems.append(f"{_at(where, path)}: a {kind} entry is a mapping with a `plugin:` key {_did_you_mean('', valid())}")
                continue
            name = entry["plugin"]
            info = registry.info(str(name), kind)
            loc = _at(where, path + ("plugin",))
            if info is None:
                problems.append(f"{loc}: unknown {kind} plugin {name!r} {_did_you_mean(name, valid())}")
            elif info.status != "ok":
                problems.append(f"{loc}: plugin {name!r} is unavailable: {info.error} (see `navaid plugins`)")
            elif info.kind != kind:
                problems.append(f"{loc}: {name!r} is a {info.kind} plugin, not a {kind} {_did_you_mean(name, valid())}")
    return problems


def _model_at(data: Any, path: Path_, registry: Registry) -> type[BaseModel] | None:
    """The Config model that validates the mapping at ``path`` (for the valid-keys list)."""
    if not path:
        return Profile
    if path[0] == "run" and len(path) == 1:
        return RunSettings
    key = path[0]
    for kind, (k, is_list) in KIND_KEYS.items():
        if k != key:
            continue
        entry = data.get(key)
        if is_list:
            if len(path) < 2 or not isinstance(entry, list) or not isinstance(path[1], int) or path[1] >= len(entry):
                return None
            entry = entry[path[1]]
        if isinstance(entry, dict):
            try:
                return registry.get(str(entry.get("plugin")), kind).Config
            except LookupError:
                return None
    return None


def _strip_tags(loc: tuple, data: Any) -> tuple:
    """Remove the discriminator tag pydantic inserts into error locations."""
    out: list[Any] = []
    node = data
    for part in loc:
        if isinstance(node, dict) and part not in node and isinstance(part, str) and node.get("plugin") == part:
            continue
        if isinstance(part, str) and part.startswith("function-") :
            continue
        out.append(part)
        if isinstance(node, dict):
            node = node.get(part)
        elif isinstance(node, list) and isinstance(part, int) and part < len(node):
            node = node[part]
        else:
            node = None
    return tuple(out)


def _describe(err: dict, data: dict, registry: Registry, where: dict) -> str:
    loc = _strip_tags(tuple(err["loc"]), data)
    dotted = _printable(".".join(map(str, loc)))
    if err["type"] == "extra_forbidden":
        model = _model_at(data, loc[:-1], registry)
        valid = [k for k in (model.model_fields if model else {}) if k != "source"]
        if model is not None and issubclass(model, PluginConfig):
            owner = data
            for p in loc[:-1]:
                owner = owner[p]
            what = f"for plugin {owner.get('plugin')!r}"
        else:
            what = f"in `{'.'.join(map(str, loc[:-1])) or 'the profile'}`"
        return f"{_at(where, loc, key=True)}: unknown key {loc[-1]!r} {what} {_did_you_mean(loc[-1], valid)}"
    value = err.get("input")
    shown = f" (got {value!r})" if not isinstance(value, (dict, list)) and err["type"] != "missing" else ""
    msg = err["msg"]
    if err["type"] == "literal_error":
        msg = f"must be {err.get('ctx', {}).get('expected', msg)}"
    return f"{_at(where, loc)}: `{dotted}` {msg[0].lower() + msg[1:]}{shown}"


def profile_from_dict(
    data: dict[str, Any],
    registry: Registry,
    source: str = "<dict>",
    overrides: list[str] = (),
    where: dict | None = None,
) -> Profile:
    """Validate plain profile data (already merged with ``extends``) against the registry."""
    where = where if where is not None else {(): (source, 1, 1)}
    data = copy.deepcopy(data)
    for text in overrides:
        _apply_override(data, text, where)
    data.pop("extends", None)
    problems = _check_plugins(data, registry, where)
    if problems:
        raise ProfileError(problems)
    model = _profile_model(registry, _named_plugins(data))
    try:
        profile = model.model_validate({**data, "source": source})
    except ValidationError as exc:
        raise ProfileError([_describe(e, data, registry, where) for e in exc.errors()]) from None
    return profile


def load_profile(path: str | Path, registry: Registry, overrides: list[str] = ()) -> Profile:
    """Read, resolve ``extends``, apply ``--set`` overrides, and validate a profile file."""
    path = Path(path)
    where: dict = {}
    data = _load_with_extends(path, where)
    if "name" not in data:
        data["name"] = path.stem
    return profile_from_dict(data, registry, source=str(path), overrides=overrides, where=where)
