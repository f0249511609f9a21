"""The argparse flags the ``lerobot-dextac-*`` tools took in 0.1.0 (``--first-seed 5``, ``--sizes 30 50``,
``--report-only``, positional folders), rewritten into the draccus flags that replace them, with one
deprecation message naming each old flag and its replacement. They keep working for this release only
(``REMOVED_IN``).

What is rewritten, per tool (``LegacyFlags``): a hyphenated flag whose underscored name is a field
(``--first-seed`` -> ``--first_seed``), a flag renamed outright (``--episode`` -> ``--episode_index``), a bare
switch (``--reasons`` -> ``--reasons=true``, ``--web`` -> ``--mode=distant``), space-separated list values
(``--sizes 30 50`` -> ``--sizes=[30,50]``) and positional arguments (``lerobot-dextac-repair ROOT`` ->
``--root=ROOT``). Draccus flags pass through unchanged, so old and new forms may be mixed."""

from __future__ import annotations

import dataclasses
import json
import sys
import types
import typing
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

REMOVED_IN = "0.2.0"
BOOL_WORDS = frozenset({"true", "false", "True", "False", "yes", "no", "1", "0"})


@dataclass(frozen=True)
class LegacyFlags:
    """One tool's 0.1.0 argparse interface, as far as its names and forms differ from its draccus config."""

    # Config fields the old positional arguments filled, in order; a list field takes all the rest.
    positional: tuple[str, ...] = ()
    # Old flag -> config field, where the name changed beyond hyphens (hyphenated names map by themselves).
    renamed: Mapping[str, str] = field(default_factory=dict)
    # Old store_true flag -> the draccus flags it means (``--web`` -> ``("--mode=distant",)``).
    switches: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    # Old flag taking a value -> the draccus flags for that value, where no field takes it as it is.
    converted: Mapping[str, Callable[[str], tuple[str, ...]]] = field(default_factory=dict)


def field_types(config_cls: type) -> dict[str, object]:
    """Every field path of a draccus config (``policy_options.batch_size``) -> its type, nested configs
    included."""
    out: dict[str, object] = {}
    hints = typing.get_type_hints(config_cls)
    for f in dataclasses.fields(config_cls):
        kind = hints.get(f.name, f.type)
        if dataclasses.is_dataclass(kind):
            out.update({f"{f.name}.{k}": v for k, v in field_types(kind).items()})
        else:
            out[f.name] = kind
    return out


def _kinds(kind: object) -> set[object]:
    """The types an annotation allows, ``X | None`` unwrapped."""
    if typing.get_origin(kind) in (typing.Union, types.UnionType):
        return {typing.get_origin(a) or a for a in typing.get_args(kind) if a is not type(None)}
    return {typing.get_origin(kind) or kind}


def _list_value(values: list[str], kind: object) -> str:
    """Old nargs values as one draccus list: strings JSON-quoted (spaces, commas), numbers as written."""
    sequences = [k for k in (kind, *typing.get_args(kind)) if typing.get_origin(k) in (list, tuple)]
    item = typing.get_args(sequences[0])[0] if sequences else str
    if item is str or item is object:
        return json.dumps(values)
    return "[" + ",".join(values) + "]"


def translate(argv: list[str], config_cls: type, legacy: LegacyFlags) -> tuple[list[str], list[tuple[str, str]]]:
    """``argv`` with every old-style flag rewritten; and (old, new) for each one rewritten."""
    kinds = field_types(config_cls)
    out: list[str] = []
    changed: list[tuple[str, str]] = []
    positionals: list[str] = []
    i = 0

    def take_values() -> list[str]:
        nonlocal i
        start = i
        while i < len(argv) and not argv[i].startswith("--"):
            i += 1
        return argv[start:i]

    while i < len(argv):
        tok = argv[i]
        i += 1
        if not tok.startswith("-") or tok == "-":
            positionals.append(tok)
            continue
        name, eq, value = tok.partition("=")
        if name in legacy.switches:
            new = legacy.switches[name]
            out += new
            changed.append((tok, " ".join(new)))
            continue
        if name in legacy.converted:
            if not eq:
                value = argv[i] if i < len(argv) else ""
                i += 1
            new = legacy.converted[name](value)
            out += new
            if new != (f"{name}={value}",):  # the draccus form passes as it is
                changed.append((f"{name} {value}", " ".join(new)))
            continue
        bare = name[2:]
        path = legacy.renamed.get(name)
        if path is None and "-" in bare and bare.replace("-", "_") in kinds:
            path = bare.replace("-", "_")
        renamed = path is not None
        path = path or bare
        if path not in kinds:  # not a field: a draccus flag of its own (--config_path, -h), passed on as written
            out.append(tok)
            if not eq and tok.startswith("--") and i < len(argv) and not argv[i].startswith("--"):
                out.append(argv[i])
                i += 1
            continue
        allowed = _kinds(kinds[path])
        if bool in allowed and not eq:
            if i < len(argv) and argv[i] in BOOL_WORDS:
                value, i = argv[i], i + 1
            else:
                value, renamed = "true", True  # an argparse store_true switch
        elif allowed & {list, tuple} and not (eq and value.startswith("[")):
            values = [value] if eq else take_values()
            if len(values) == 1 and values[0].startswith("["):
                value = values[0]
            else:
                value, renamed = _list_value(values, kinds[path]), True
            tok = " ".join([name, *values]) if not eq else tok
        elif not eq:
            value = argv[i] if i < len(argv) else ""
            i += 1
            tok = f"{name} {value}"
        new = f"--{path}={value}"
        out.append(new)
        if renamed:
            changed.append((tok, new))
    out += _positional_flags(positionals, kinds, legacy, changed)
    return out, changed


def _positional_flags(positionals: list[str], kinds: dict[str, object], legacy: LegacyFlags,
                      changed: list[tuple[str, str]]) -> list[str]:
    """The old positional arguments as draccus flags; the ones no field takes are passed on for draccus to
    refuse."""
    out: list[str] = []
    rest = list(positionals)
    for path in legacy.positional:
        if not rest:
            break
        if _kinds(kinds[path]) & {list, tuple}:
            values, rest = rest, []
            new = f"--{path}={_list_value(values, kinds[path])}"
        else:
            values, rest = rest[:1], rest[1:]
            new = f"--{path}={values[0]}"
        out.append(new)
        changed.append((" ".join(values), new))
    return out + rest


def rewrite_legacy_flags(argv: list[str], config_cls: type, legacy: LegacyFlags, prog: str) -> list[str]:
    """``argv`` as draccus flags; prints one deprecation message to stderr when any old flag was used."""
    args, changed = translate(argv, config_cls, legacy)
    if changed:
        lines = "\n".join(f"  {old}  ->  {new}" for old, new in changed)
        print(f"{prog}: the 0.1.0 argparse flags are deprecated and go in {REMOVED_IN}; write them as draccus flags:\n"
              f"{lines}", file=sys.stderr)
    return args
