# Copyright 2025 Roofbolter control maintainers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
YAML reading and value checking shared by the parameter, scenario and preset loaders (no ROS).

* :func:`load_yaml` is the project's one YAML loader.  It reads the YAML 1.2 core schema
  (``1e-3`` and ``21.9e6`` are floats, ``yes``/``on`` and ``2024-01-01`` stay strings,
  ``0755`` is the decimal 755, ``0o17`` octal, ``0x1f`` hex), rejects duplicate keys and
  aliases, and refuses before or while parsing, with a one-line error naming the file: a file
  larger than :data:`MAX_BYTES`, bytes that are not UTF-8, nesting deeper than
  :data:`MAX_DEPTH`, more than :data:`MAX_NODES` nodes, integers longer than
  :data:`MAX_INT_DIGITS` digits.  So a bad file costs well under a second, whatever its size.
* :func:`parse_value` types one command-line value (``--set k=v``) by the same rules.
* :func:`package_path` finds a file a package ships (``config/``, ``scenarios/``; the caller
  names the package) in the source tree or, once installed, in ``share/<package>``
  (through ament_index_python when it is there).

Pure: imports no ROS and no other roofbolter package.
"""

import math
import numbers
import os
import re
import stat
from typing import Any, Callable, Collection, Optional, Union

import yaml


MAX_BYTES = 1 << 20
"""Largest YAML file read (bytes, 1 MiB); checked before the file is parsed."""

MAX_DEPTH = 32
"""Deepest nesting of mappings and sequences in a YAML file (count)."""

MAX_NODES = 10000
"""Most nodes (scalars, mappings, sequences) in a YAML file (count)."""

MAX_INT_DIGITS = 100
"""Longest integer literal (characters)."""

MAX_MAGNITUDE = 1e12
"""Largest magnitude :func:`check_number` accepts by default (in the field's SI unit)."""

_CORE_RESOLVERS = (
    # YAML 1.2 core schema, section 10.3.2; int before float, so '3' is an int
    ('tag:yaml.org,2002:null', r'^(?:~|null|Null|NULL|)$', ['~', 'n', 'N', '']),
    ('tag:yaml.org,2002:bool', r'^(?:true|True|TRUE|false|False|FALSE)$', list('tTfF')),
    ('tag:yaml.org,2002:int', r'^(?:[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+)$',
     list('-+0123456789')),
    ('tag:yaml.org,2002:float',
     r'^(?:[-+]?(?:\.[0-9]+|[0-9]+\.[0-9]*)(?:[eE][-+]?[0-9]+)?'
     r'|[-+]?[0-9]+[eE][-+]?[0-9]+'
     r'|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$',
     list('-+0123456789.')),
)


# libyaml's parser (C, when PyYAML has it) turns the text into events; the composer that
# builds the nodes from them is PyYAML's Python one, so that depth and node limits apply.
class _PyParser(yaml.reader.Reader, yaml.scanner.Scanner, yaml.parser.Parser):
    """PyYAML's own parser, used where PyYAML was built without libyaml."""

    def __init__(self, stream):
        yaml.reader.Reader.__init__(self, stream)
        yaml.scanner.Scanner.__init__(self)
        yaml.parser.Parser.__init__(self)


try:
    from yaml.cyaml import CParser as _Parser
except ImportError:  # PyYAML without libyaml
    _Parser = _PyParser


class _Loader(yaml.composer.Composer, _Parser, yaml.constructor.SafeConstructor,
              yaml.resolver.Resolver):
    """Safe loader: YAML 1.2 core schema, no aliases, no duplicate keys, bounded size."""

    def __init__(self, stream):
        _Parser.__init__(self, stream)
        yaml.composer.Composer.__init__(self)
        yaml.constructor.SafeConstructor.__init__(self)
        yaml.resolver.Resolver.__init__(self)
        self._depth = 0
        self._nodes = 0

    def compose_node(self, parent, index):
        event = self.peek_event()
        if isinstance(event, yaml.AliasEvent):
            raise yaml.composer.ComposerError(
                None, None, 'aliases (*%s) are not supported' % event.anchor, event.start_mark)
        self._nodes += 1
        if self._nodes > MAX_NODES:
            raise yaml.composer.ComposerError(
                None, None, 'more than %d nodes' % MAX_NODES, event.start_mark)
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                raise yaml.composer.ComposerError(
                    None, None, 'nested deeper than %d levels' % MAX_DEPTH, event.start_mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


_Loader.yaml_implicit_resolvers = {}
for _tag, _regexp, _first in _CORE_RESOLVERS:
    _Loader.add_implicit_resolver(_tag, re.compile(_regexp), _first)


def _construct_int(loader, node):
    text = loader.construct_scalar(node)
    if len(text) > MAX_INT_DIGITS:
        raise yaml.constructor.ConstructorError(
            None, None, 'integer longer than %d digits' % MAX_INT_DIGITS, node.start_mark)
    if text.startswith('0o'):
        return int(text[2:], 8)
    if text.startswith('0x'):
        return int(text[2:], 16)
    return int(text, 10)


def _construct_float(loader, node):
    text = loader.construct_scalar(node)
    lower = text.lower()
    if lower.endswith('.inf'):
        return -math.inf if lower.startswith('-') else math.inf
    if lower == '.nan':
        return math.nan
    return float(text)


def _construct_mapping(loader, node, deep=False):
    result = {}
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=deep)
        try:
            hash(key)
        except TypeError:
            raise yaml.constructor.ConstructorError(
                'while constructing a mapping', node.start_mark,
                'found a %s as a key' % type(key).__name__, key_node.start_mark) from None
        if key in result:
            raise yaml.constructor.ConstructorError(
                'while constructing a mapping', node.start_mark,
                'found duplicate key %r' % (key,), key_node.start_mark)
        result[key] = loader.construct_object(value_node, deep=deep)
    return result


_Loader.add_constructor('tag:yaml.org,2002:int', _construct_int)
_Loader.add_constructor('tag:yaml.org,2002:float', _construct_float)
_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def _read_text(path, error_class):
    try:
        info = os.stat(path)
        if not stat.S_ISREG(info.st_mode):
            raise error_class('cannot read file: not a regular file', field='', source=path)
        if info.st_size > MAX_BYTES:
            raise error_class('file too large: %d bytes (limit %d)' % (info.st_size, MAX_BYTES),
                              field='', source=path)
        with open(path, 'rb') as stream:
            data = stream.read(MAX_BYTES + 1)
    except OSError as err:
        raise error_class('cannot read file: %s' % err.strerror, field='', source=path) from err
    if len(data) > MAX_BYTES:
        raise error_class('file too large: more than %d bytes' % MAX_BYTES, field='',
                          source=path)
    try:
        return data.decode('utf-8')
    except UnicodeDecodeError as err:
        line = data.count(b'\n', 0, err.start) + 1
        raise error_class('not UTF-8 text: byte 0x%02x at offset %d (line %d)'
                          % (data[err.start], err.start, line), field='', source=path) from None


def load_yaml(path: Union[str, 'os.PathLike[str]'], error_class: Callable[..., Exception]) -> Any:
    """
    Read one YAML document from ``path`` (YAML 1.2 core schema, see the module docstring).

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    error_class : callable
        The exception class raised, called as ``error_class(message, field=..., source=...)``.

    Returns
    -------
    object
        The document: a dict, list or scalar (None for an empty file).

    Raises
    ------
    Exception
        ``error_class`` (naming the file) if it cannot be read, is too large, is not UTF-8,
        or cannot be parsed within the limits; the position is in the message where known.
    """
    path = os.fspath(path)
    text = _read_text(path, error_class)
    try:
        return yaml.load(text, Loader=_Loader)  # noqa: S506 (safe loader subclass)
    except yaml.YAMLError as err:
        mark = getattr(err, 'problem_mark', None)
        where = '' if mark is None else \
            ' at line %d, column %d' % (mark.line + 1, mark.column + 1)
        problem = getattr(err, 'problem', None) or str(err).replace('\n', ' ')
        raise error_class('malformed YAML%s: %s' % (where, problem),
                          field='', source=path) from None


def parse_value(text: str) -> Any:
    """
    Type one plain value the way :func:`load_yaml` types a scalar in a file (YAML 1.2 core).

    ``'1e-3'`` -> 0.001, ``'3'`` -> 3, ``'true'`` -> True, ``'null'`` or ``''`` -> None,
    ``'.inf'`` -> inf, ``'yes'`` -> 'yes', ``'a: b'`` -> 'a: b' (never a mapping or list);
    surrounding white space is ignored.

    Parameters
    ----------
    text : str
        The value as typed on the command line (no unit: the value is in the SI unit of
        the field it is assigned to).

    Returns
    -------
    int, float, bool, str or None
        The typed scalar.

    Raises
    ------
    ValueError
        For an integer longer than :data:`MAX_INT_DIGITS` digits or another value the
        YAML 1.2 core schema refuses.
    """
    text = str(text).strip()
    loader = _Loader('')
    try:
        tag = loader.resolve(yaml.ScalarNode, text, (True, False))
        return loader.construct_object(yaml.ScalarNode(tag, text))
    except yaml.YAMLError as err:
        raise ValueError('%s: %r' % (getattr(err, 'problem', None) or err, text[:40])) from None
    finally:
        loader.dispose()


def package_path(*parts: str, package: str) -> str:
    """
    Return the absolute path of a file shipped with ``package``, e.g. ('config', 'x.yaml').

    Parameters
    ----------
    *parts : str
        Path components below the package directory.
    package : str
        The package that ships the file (keyword-only: this module names no other package).

    Returns
    -------
    str
        The path in the source tree (``src/<package>/<parts>``, next to this package's
        source) if it exists, else in the installed share directory if it exists there,
        else the source-tree path.
    """
    here = os.path.dirname(os.path.realpath(__file__))
    source_tree = os.path.join(os.path.dirname(os.path.dirname(here)), package, *parts)
    if os.path.exists(source_tree):
        return source_tree
    try:
        from ament_index_python.packages import get_package_share_directory
        share = get_package_share_directory(package)
    except Exception:  # noqa: B902 (not installed, or no ament index on this machine)
        return source_tree
    installed = os.path.join(share, *parts)
    return installed if os.path.exists(installed) else source_tree


# ---------------------------------------------------------------------------------------------
# value checks; each raises error_class('<field>: <reason>, got <value>')


def is_number(value: Any) -> bool:
    """
    Return True for int/float (numpy scalars too), False for bool and everything else.

    Parameters
    ----------
    value : object
        Any value.

    Returns
    -------
    bool
        Whether ``value`` is a real number other than a bool.
    """
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def check_number(value: Any, field: str, error_class: Callable[..., Exception],
                 unit: str = '', source: str = '', low: Optional[float] = None,
                 high: Optional[float] = None, low_open: bool = False,
                 high_open: bool = False, magnitude: float = MAX_MAGNITUDE) -> float:
    """
    Check that ``value`` is a finite real number within the bounds; return it as float.

    ``low``/``high`` are inclusive unless ``low_open``/``high_open``; ``|value|`` must not
    exceed ``magnitude`` (default :data:`MAX_MAGNITUDE`), so that sums and products of
    checked values cannot overflow.

    Parameters
    ----------
    value : object
        The value to check (in the field's SI unit).
    field : str
        The field's dotted name, for the message.
    error_class : callable
        The exception class raised, called as ``error_class(message, field=..., source=...)``.
    unit : str
        The field's SI unit, for the message (e.g. 'Pa').
    source : str
        The file the value came from, for the message.
    low, high : float, optional
        Bounds (in the field's SI unit); None: unbounded.
    low_open, high_open : bool
        Whether the bound itself is excluded.
    magnitude : float
        Largest ``|value|`` accepted (in the field's SI unit).

    Returns
    -------
    float
        ``value`` as float.

    Raises
    ------
    Exception
        ``error_class`` for a non-number, a non-finite value or one out of bounds.
    """
    unit_text = (' ' + unit) if unit else ''
    if not is_number(value):
        raise error_class('%s: must be a number%s, got %s %r'
                          % (field, unit_text and ' (' + unit + ')', type(value).__name__,
                             value), field=field, source=source)
    try:
        value = float(value)
    except OverflowError:
        value = math.inf if value > 0 else -math.inf
    if not math.isfinite(value):
        raise error_class('%s: must be finite, got %r' % (field, value),
                          field=field, source=source)
    if abs(value) > magnitude:
        raise error_class('%s: must be within +-%s%s, got %r'
                          % (field, _fmt(magnitude), unit_text, value),
                          field=field, source=source)
    if low is not None and (value <= low if low_open else value < low):
        raise error_class('%s: must be %s %s%s, got %r'
                          % (field, '>' if low_open else '>=', _fmt(low), unit_text, value),
                          field=field, source=source)
    if high is not None and (value >= high if high_open else value > high):
        raise error_class('%s: must be %s %s%s, got %r'
                          % (field, '<' if high_open else '<=', _fmt(high), unit_text, value),
                          field=field, source=source)
    return value


def check_int(value: Any, field: str, error_class: Callable[..., Exception], source: str = '',
              low: Optional[int] = None, high: Optional[int] = None) -> int:
    """
    Check that ``value`` is an integer (not bool) within [low, high]; return it as int.

    Parameters
    ----------
    value : object
        The value to check (a count or an index: no unit).
    field : str
        The field's dotted name, for the message.
    error_class : callable
        The exception class raised, called as ``error_class(message, field=..., source=...)``.
    source : str
        The file the value came from, for the message.
    low, high : int, optional
        Inclusive bounds; None: unbounded.

    Returns
    -------
    int
        ``value`` as int.

    Raises
    ------
    Exception
        ``error_class`` for a non-integer or a value out of bounds.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise error_class('%s: must be an integer, got %s %r'
                          % (field, type(value).__name__, value), field=field, source=source)
    value = int(value)
    if low is not None and value < low:
        raise error_class('%s: must be >= %d, got %d' % (field, low, value),
                          field=field, source=source)
    if high is not None and value > high:
        raise error_class('%s: must be <= %d, got %d' % (field, high, value),
                          field=field, source=source)
    return value


def check_mapping(value: Any, field: str, error_class: Callable[..., Exception],
                  source: str = '', required: Collection[str] = (),
                  optional: Collection[str] = ()) -> dict:
    """
    Check that ``value`` is a mapping with string keys, all required present, none unknown.

    Parameters
    ----------
    value : object
        The value to check.
    field : str
        The mapping's dotted name, for the message ('' for the top level).
    error_class : callable
        The exception class raised, called as ``error_class(message, field=..., source=...)``.
    source : str
        The file the value came from, for the message.
    required, optional : collection of str
        The keys that must / may be present.

    Returns
    -------
    dict
        ``value``.

    Raises
    ------
    Exception
        ``error_class`` for a non-mapping, an unknown key or a missing required key.
    """
    label = field or 'top level'
    if not isinstance(value, dict):
        raise error_class('%s: must be a mapping, got %s' % (label, type(value).__name__),
                          field=field, source=source)
    known = set(required) | set(optional)
    for key in value:
        if not isinstance(key, str) or key not in known:
            raise error_class('%s: unknown key %r (known: %s)'
                              % (_join(field, str(key)), key, ', '.join(sorted(known))),
                              field=_join(field, str(key)), source=source)
    for key in required:
        if key not in value:
            raise error_class('%s: missing required key' % _join(field, key),
                              field=_join(field, key), source=source)
    return value


def check_string(value: Any, field: str, error_class: Callable[..., Exception],
                 source: str = '', allow_empty: bool = False) -> str:
    """
    Check that ``value`` is a string (non-empty unless allowed).

    Parameters
    ----------
    value : object
        The value to check.
    field : str
        The field's dotted name, for the message.
    error_class : callable
        The exception class raised, called as ``error_class(message, field=..., source=...)``.
    source : str
        The file the value came from, for the message.
    allow_empty : bool
        Whether an empty or blank string is accepted.

    Returns
    -------
    str
        ``value``.

    Raises
    ------
    Exception
        ``error_class`` for a non-string, or an empty one unless allowed.
    """
    if not isinstance(value, str):
        raise error_class('%s: must be a string, got %s %r'
                          % (field, type(value).__name__, value), field=field, source=source)
    if not allow_empty and not value.strip():
        raise error_class('%s: must not be empty' % field, field=field, source=source)
    return value


def _join(prefix, key):
    return key if not prefix else '%s.%s' % (prefix, key)


def _fmt(x):
    return '%g' % x
