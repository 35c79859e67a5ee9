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

"""Message definitions and type hashes as rosbag2 stores them, without importing ROS.

`message_definition('pkg/msg/Type')` returns the 'ros2msg' text rosbag2's
LocalMessageDefinitionSource writes into an MCAP Schema: the type's installed .msg file
verbatim (comments included), then every dependency found by rosbag2's field regex, in sorted
order, depth first, each once, introduced by a line of 80 '=' and 'MSG: pkg/Type' (the name as
the field spells it).  The files are found on AMENT_PREFIX_PATH, like
ament_index_cpp::get_package_share_directory does.

`type_hash('pkg/msg/Type')` returns the RIHS01 hash the rosidl generator installed in
`<prefix>/share/<pkg>/msg/<Type>.json`; where that file is missing it is computed by rosbags
from the definition (for every installed type the two agree; the tests check this).

When a type is not installed at all, rosbags' built-in ROS 2 Jazzy type store is the fallback
(its definitions carry no comments).
"""

import json
import os
from pathlib import Path
import re
from typing import List, Literal, Optional, Set, Tuple

SEPARATOR = '=' * 80

# rosbag2_cpp local_message_definition_source.cpp: MSG_FIELD_TYPE_REGEX and PRIMITIVE_TYPES
_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_PRIMITIVES = frozenset((
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16', 'int32',
    'uint32', 'int64', 'uint64', 'string'))
_NAME = re.compile(
    r'^([a-zA-Z][a-zA-Z0-9_]*)/(?:([a-zA-Z][a-zA-Z0-9_]*)/)?([a-zA-Z][a-zA-Z0-9_]*)$')


class DefinitionNotFound(LookupError):
    """Neither an installed .msg file nor rosbags' type store knows the type."""


def split_type(msgtype: str) -> Tuple[str, str, str]:
    """
    Split 'pkg/msg/Type' or 'pkg/Type' into (pkg, 'msg', Type).

    Parameters
    ----------
    msgtype : str
        A message type name.

    Returns
    -------
    tuple of str
        The package, the interface namespace ('msg' when the name has none) and the type.

    Raises
    ------
    DefinitionNotFound
        ``msgtype`` is not a name like pkg/msg/Type or pkg/Type.
    """
    match = _NAME.match(msgtype)
    if not match:
        raise DefinitionNotFound(f'{msgtype!r} is not a message type name like pkg/msg/Type')
    return match.group(1), match.group(2) or 'msg', match.group(3)


def full_name(msgtype: str) -> str:
    """
    Normalise 'pkg/Type' to 'pkg/msg/Type'.

    Parameters
    ----------
    msgtype : str
        A message type name.

    Returns
    -------
    str
        The name with its interface namespace.

    Raises
    ------
    DefinitionNotFound
        ``msgtype`` is not a message type name.
    """
    pkg, ns, name = split_type(msgtype)
    return f'{pkg}/{ns}/{name}'


def share_directory(package: str) -> Optional[Path]:
    """
    Return `<prefix>/share/<package>` of the first prefix on AMENT_PREFIX_PATH that has it.

    Parameters
    ----------
    package : str
        A ROS package name.

    Returns
    -------
    Path or None
        The share directory, or None when no prefix registers the package.
    """
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if not prefix:
            continue
        marker = Path(prefix, 'share', 'ament_index', 'resource_index', 'packages', package)
        if marker.exists():
            return Path(prefix, 'share', package)
    return None


def _interface_file(msgtype: str, suffix: str) -> Optional[Path]:
    pkg, ns, name = split_type(msgtype)
    share = share_directory(pkg)
    if share is None:
        return None
    path = share / ns / f'{name}{suffix}'
    return path if path.is_file() else None


def _dependencies(text: str, package: str) -> List[str]:
    deps: Set[str] = set()
    for match in _FIELD_TYPE.finditer(text):
        typ = match.group(1)
        if typ in _PRIMITIVES:
            continue
        deps.add(typ if '/' in typ else f'{package}/{typ}')
    return sorted(deps)


def installed_message_definition(msgtype: str) -> Optional[str]:
    """
    Return the rosbag2-style full definition from installed .msg files, or None.

    Parameters
    ----------
    msgtype : str
        A message type name.

    Returns
    -------
    str or None
        The definition text, or None when the type or one of its dependencies has no
        installed .msg file.

    Raises
    ------
    DefinitionNotFound
        ``msgtype`` is not a message type name.
    """
    seen: Set[str] = set()

    def append(typ: str, depth: int) -> str:
        if depth <= 0:
            raise DefinitionNotFound(f'recursion too deep resolving {msgtype}')
        path = _interface_file(typ, '.msg')
        if path is None:
            raise DefinitionNotFound(typ)
        text = path.read_text(encoding='utf-8')
        result = text
        for dep in _dependencies(text, split_type(typ)[0]):
            if dep not in seen:
                seen.add(dep)
                result += f'\n{SEPARATOR}\nMSG: {dep}\n' + append(dep, depth - 1)
        return result

    try:
        return append(msgtype, 50)
    except DefinitionNotFound:
        return None


def _builtin_store():
    from rosbags.typesys import get_typestore
    from rosbags.typesys import Stores
    return get_typestore(Stores.ROS2_JAZZY)


def message_definition(msgtype: str) -> str:
    """
    Return the ros2msg full definition text of `msgtype` (see module docstring).

    Parameters
    ----------
    msgtype : str
        A message type name.

    Returns
    -------
    str
        The definition, from the installed .msg files or else rosbags' Jazzy type store.

    Raises
    ------
    DefinitionNotFound
        Neither source knows the type, or ``msgtype`` is not a message type name.
    """
    text = installed_message_definition(msgtype)
    if text is not None:
        return text
    store = _builtin_store()
    name = full_name(msgtype)
    if name not in store.fielddefs:
        raise DefinitionNotFound(
            f'no definition of {msgtype}: no {msgtype}.msg under AMENT_PREFIX_PATH '
            f'(source the workspace) and rosbags does not know it')
    generated, _ = store.generate_msgdef(name, ros_version=2)
    return generated


def computed_type_hash(msgtype: str, definition: str) -> str:
    """
    Compute the RIHS01 hash of `msgtype` from its full definition text with rosbags.

    Parameters
    ----------
    msgtype : str
        A message type name.
    definition : str
        Its full ros2msg definition (:func:`message_definition`).

    Returns
    -------
    str
        The hash, 'RIHS01_' and 64 hexadecimal digits.
    """
    from rosbags.typesys import get_types_from_msg
    from rosbags.typesys import get_typestore
    from rosbags.typesys import Stores
    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(definition, full_name(msgtype)))
    return store.hash_rihs01(full_name(msgtype))


def installed_type_hash(msgtype: str) -> Optional[str]:
    """
    Return the RIHS01 hash from the installed `<Type>.json`, or None.

    Parameters
    ----------
    msgtype : str
        A message type name.

    Returns
    -------
    str or None
        The hash, or None when the file is missing, unreadable or does not list the type.
    """
    path = _interface_file(msgtype, '.json')
    if path is None:
        return None
    try:
        data = json.loads(path.read_text(encoding='utf-8'))
    except (OSError, ValueError):
        return None
    name = full_name(msgtype)
    for entry in data.get('type_hashes', []):
        if entry.get('type_name') == name:
            return entry.get('hash_string')
    return None


def type_hash(msgtype: str, definition: Optional[str] = None) -> str:
    """
    Return the RIHS01 type hash of `msgtype` (installed JSON first, computed otherwise).

    Parameters
    ----------
    msgtype : str
        A message type name.
    definition : str or None
        Its full definition for the computed hash (None: :func:`message_definition`).

    Returns
    -------
    str
        The hash.

    Raises
    ------
    DefinitionNotFound
        No hash is installed and no definition is known.
    """
    found = installed_type_hash(msgtype)
    if found:
        return found
    return computed_type_hash(msgtype, definition or message_definition(msgtype))


def leading_stamp(definition: str) -> bool:
    """Tell whether the first field is a std_msgs/Header or builtin_interfaces/Time.

    Such messages carry their stamp (int32 sec, uint32 nanosec) right after the 4-byte CDR
    encapsulation header, which the recorder reads without deserialising.

    Parameters
    ----------
    definition : str
        A full ros2msg definition.

    Returns
    -------
    bool
        True when the first field of the main section is a Header or a Time.
    """
    for raw in definition.split('\n'):
        line = raw.split('#', 1)[0].strip()
        if not line:
            continue
        if line.startswith(SEPARATOR):
            return False
        tokens = line.split()
        constant = len(tokens) >= 2 and (
            '=' in tokens[1] or (len(tokens) > 2 and tokens[2].startswith('=')))
        if constant:
            continue  # a constant, e.g. 'uint8 STATE_WAITING = 0'
        return tokens[0] in ('std_msgs/Header', 'std_msgs/msg/Header', 'Header',
                             'builtin_interfaces/Time', 'builtin_interfaces/msg/Time')
    return False


_EIGHT_BYTE_TYPES = frozenset(('uint64', 'int64', 'float64'))


def step_field_index(definition: str) -> Optional[int]:
    """Return how many 8-byte fields lie between the leading Header and `uint64 step`.

    The per-step messages start with ``std_msgs/Header header``, then optionally fixed 8-byte
    fields (RotationMeasurement and ValveCommand carry ``uint64 epoch``), then
    ``uint64 step``.

    Parameters
    ----------
    definition : str
        A full ros2msg definition.

    Returns
    -------
    int or None
        That count (0 for ``Header, step``), or None when the definition (its first, main
        section) does not have this layout.
    """
    fields: List[Tuple[str, str]] = []
    for raw in definition.split('\n'):
        line = raw.split('#', 1)[0].strip()
        if not line:
            continue
        if line.startswith(SEPARATOR):
            break
        tokens = line.split()
        if len(tokens) < 2 or '=' in line:
            continue  # a constant, e.g. 'uint8 STATE_WAITING = 0'
        fields.append((tokens[0], tokens[1]))
    if not fields or fields[0][0] not in ('std_msgs/Header', 'std_msgs/msg/Header', 'Header'):
        return None
    for index, (typ, name) in enumerate(fields[1:]):
        if name == 'step':
            return index if typ == 'uint64' else None
        if typ not in _EIGHT_BYTE_TYPES:
            return None
    return None


def read_header_step(cdr: bytes, skip: int = 0) -> Optional[int]:
    """Return the uint64 `step` that follows a leading std_msgs/Header in a CDR message.

    Layout after the 4-byte encapsulation header: stamp (8 bytes), frame_id (uint32 length
    including the NUL, then the bytes), padding to 8, then `skip` 8-byte fields (see
    `step_field_index`), then step.

    Parameters
    ----------
    cdr : bytes
        The serialised message, encapsulation header included.
    skip : int
        The 8-byte fields between the Header and ``step``.

    Returns
    -------
    int or None
        The step, or None when the bytes are too short.
    """
    if len(cdr) < 16:
        return None
    order: Literal['little', 'big'] = 'little' if cdr[1] & 0x01 else 'big'
    length = int.from_bytes(cdr[12:16], order)
    pos = ((12 + length + 7) & ~7) + 8 * skip
    if len(cdr) < 4 + pos + 8:
        return None
    return int.from_bytes(cdr[4 + pos:12 + pos], order)


def read_stamp_ns(cdr: bytes) -> int:
    """
    Return the leading Header/Time stamp of a CDR message in ns (see `leading_stamp`).

    Parameters
    ----------
    cdr : bytes
        The serialised message, encapsulation header included.

    Returns
    -------
    int
        The stamp (ns), 0 when the bytes are too short.
    """
    if len(cdr) < 12:
        return 0
    order: Literal['little', 'big'] = 'little' if cdr[1] & 0x01 else 'big'
    sec = int.from_bytes(cdr[4:8], order, signed=True)
    nanosec = int.from_bytes(cdr[8:12], order, signed=False)
    return sec * 1_000_000_000 + nanosec
