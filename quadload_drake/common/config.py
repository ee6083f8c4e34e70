"""Strict configuration files: YAML read with every key of a mapping once, and the keys and
scalar types of a mapping checked against the dataclass it is read into (an unknown key, a key
given twice or a mistyped value is an :class:`InputError` naming its dotted path)."""

import dataclasses
import re

import yaml

from quadload_drake.common.errors import InputError


class _StrictLoader(yaml.SafeLoader):
    """PyYAML's safe loader that refuses a key given twice in one mapping (``safe_load`` would
    keep the last one silently)."""


def _mapping_once(loader, node):
    loader.flatten_mapping(node)
    seen = set()
    for key_node, _ in node.value:
        key = loader.construct_object(key_node)
        if key in seen:
            raise yaml.constructor.ConstructorError(
                None, None, f"the key {key!r} is given twice", key_node.start_mark
            )
        seen.add(key)
    return loader.construct_mapping(node)


_StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _mapping_once)
# YAML 1.1 reads 1e-3 (no point) as text; YAML 1.2, which Drake's own reader follows, as a number.
_StrictLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?[0-9][0-9_]*(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def read_yaml(text):
    """The YAML document ``text`` as Python data, every key of a mapping once (a config file's
    reader: a repeated key is a ``yaml.YAMLError``)."""
    return yaml.load(text, Loader=_StrictLoader)


def check_keys(data, schema, prefix="", document="world"):
    """Unknown keys and mistyped scalars of YAML ``data`` read for the dataclass ``schema`` (its
    nested dataclasses too), named by their dotted path (Drake's own message lacks it);
    ``document`` names the whole when it is not a mapping."""
    if not isinstance(data, dict):
        raise InputError(
            f"'{prefix.rstrip('.') or document}' must be a mapping, got {type(data).__name__}"
        )
    fields = {f.name: f for f in dataclasses.fields(schema)}
    for key, value in data.items():
        path = f"{prefix}{key}"
        if key not in fields:
            raise InputError(f"unknown key '{path}' (known: {', '.join(fields)})")
        ftype = fields[key].type
        if dataclasses.is_dataclass(ftype):
            check_keys(value, ftype, path + ".", document)
        elif ftype is float and (isinstance(value, bool) or not isinstance(value, (int, float))):
            raise InputError(f"'{path}' must be a number, got {value!r}")
        elif ftype is int and (isinstance(value, bool) or not isinstance(value, int)):
            raise InputError(f"'{path}' must be an integer, got {value!r}")
        elif ftype is str and not isinstance(value, str):
            raise InputError(f"'{path}' must be a string, got {value!r}")
