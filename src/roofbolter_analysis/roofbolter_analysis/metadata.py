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

"""rosbag2's metadata.yaml (version 9) and its QoS profile texts, shared by writer and reader.

metadata.yaml: `rosbag2_bagfile_information` version 9, storage_identifier mcap, every topic
with `offered_qos_profiles` as a YAML list and `type_description_hash`, per-topic and total
message counts, `files`, `custom_data`, `ros_distro`; times in ns.  The MCAP library has no
rosbag2 metadata, and rosbags' writer cannot store custom_data or the publishers' offered
QoS as Jazzy's rosbag2 does, so this part stays here.
"""

import os
from pathlib import Path
from typing import Any
from typing import Optional

import yaml

METADATA_FILE = 'metadata.yaml'
RESERVE_FILE = '.reserve'
"""Space a recording keeps free for its summary (see `writer.BagWriter`); not part of the bag."""
METADATA_VERSION = 9
ROS_DISTRO = 'jazzy'
TOP = 'rosbag2_bagfile_information'


class BagError(Exception):
    """A bag that cannot be written or read: the message names what is missing or wrong."""


# -- QoS ----------------------------------------------------------------------------------
def _duration_dict(value):
    if isinstance(value, dict):
        return {'sec': int(value.get('sec', 0)), 'nsec': int(value.get('nsec', 0))}
    ns = getattr(value, 'nanoseconds', value)
    ns = int(ns if ns is not None else 0)
    return {'sec': ns // 1_000_000_000, 'nsec': ns % 1_000_000_000}


def _policy_name(value):
    if isinstance(value, str):
        return value.lower()
    name = getattr(value, 'name', None)
    if name is not None:
        return name.lower()
    return str(value)


def qos_to_dict(profile: Any) -> dict:
    """
    Return a QoS profile as the dict rosbag2 v9 writes (string enums, {sec, nsec} times).

    Parameters
    ----------
    profile : rclpy.qos.QoSProfile or dict
        An rclpy `QoSProfile` (duck-typed, rclpy is not imported) or a dict in the same form
        (missing keys take rosbag2's defaults).

    Returns
    -------
    dict
        history, depth (count), reliability, durability, deadline and lifespan ({sec, nsec}:
        s and ns), liveliness, liveliness_lease_duration, avoid_ros_namespace_conventions.
    """
    if isinstance(profile, dict):
        get = profile.get
    else:
        def get(key, default=None):
            return getattr(profile, key, default)
    return {
        'history': _policy_name(get('history', 'keep_last')),
        'depth': int(get('depth', 0) or 0),
        'reliability': _policy_name(get('reliability', 'reliable')),
        'durability': _policy_name(get('durability', 'volatile')),
        'deadline': _duration_dict(get('deadline', {'sec': 0, 'nsec': 0})),
        'lifespan': _duration_dict(get('lifespan', {'sec': 0, 'nsec': 0})),
        'liveliness': _policy_name(get('liveliness', 'automatic')),
        'liveliness_lease_duration': _duration_dict(
            get('liveliness_lease_duration', {'sec': 0, 'nsec': 0})),
        'avoid_ros_namespace_conventions': bool(get('avoid_ros_namespace_conventions', False)),
    }


def normalize_qos_profiles(qos_profiles: Any) -> list:
    """Turn '', None, a rosbag2 YAML string or a list of profiles into a list of dicts."""
    if not qos_profiles:
        return []
    if isinstance(qos_profiles, str):
        try:
            loaded = yaml.safe_load(qos_profiles)
        except yaml.YAMLError as exc:
            raise BagError(f'offered_qos_profiles is not YAML: {exc}') from None
        if not loaded:
            return []
        if not isinstance(loaded, list):
            raise BagError('offered_qos_profiles must be a YAML list of profiles')
        qos_profiles = loaded
    if isinstance(qos_profiles, dict) or hasattr(qos_profiles, 'reliability'):
        qos_profiles = [qos_profiles]
    return [qos_to_dict(p) for p in qos_profiles]


def qos_yaml(profiles: list) -> str:
    """Return profiles as the YAML text rosbag2 stores in a channel's metadata."""
    if not profiles:
        return '[]'
    return yaml.safe_dump(profiles, sort_keys=False, default_flow_style=False).rstrip('\n')


# -- metadata.yaml ------------------------------------------------------------------------
def metadata_dict(files: list, topics: list, custom_data: Optional[dict] = None,
                  compression_format: str = '', compression_mode: str = '') -> dict:
    """Build the inner metadata.yaml mapping (rosbag2 version 9).

    Parameters
    ----------
    files : list of (name, start_ns, end_ns, message_count)
        The storage files; times are log times (ns).
    topics : list of dict
        name, type, serialization_format, offered_qos_profiles, type_description_hash,
        message_count.
    custom_data : dict or None
        String key/values.
    compression_format, compression_mode : str
        rosbag2's file-level compression ('' for MCAP chunk compression).

    Returns
    -------
    dict
        The mapping under `rosbag2_bagfile_information`.
    """
    starts = [f[1] for f in files if f[3]]
    ends = [f[2] for f in files if f[3]]
    start = min(starts) if starts else 0
    end = max(ends) if ends else 0
    return {
        'version': METADATA_VERSION,
        'storage_identifier': 'mcap',
        'duration': {'nanoseconds': end - start},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': sum(f[3] for f in files),
        'topics_with_message_count': [
            {
                'topic_metadata': {
                    'name': t['name'],
                    'type': t['type'],
                    'serialization_format': t.get('serialization_format', 'cdr'),
                    'offered_qos_profiles': t.get('offered_qos_profiles', []),
                    'type_description_hash': t.get('type_description_hash', ''),
                },
                'message_count': t['message_count'],
            }
            for t in topics
        ],
        'compression_format': compression_format,
        'compression_mode': compression_mode,
        'relative_file_paths': [f[0] for f in files],
        'files': [
            {
                'path': name,
                'starting_time': {'nanoseconds_since_epoch': fstart if count else 0},
                'duration': {'nanoseconds': (fend - fstart) if count else 0},
                'message_count': count,
            }
            for name, fstart, fend, count in files
        ],
        'custom_data': dict(custom_data) if custom_data else None,
        'ros_distro': os.environ.get('ROS_DISTRO') or ROS_DISTRO,
    }


def dump_yaml(data: Any) -> str:
    """Return `data` as block YAML text in insertion order."""
    return yaml.safe_dump(data, sort_keys=False, default_flow_style=False, width=1000)


def write_metadata_file(bagdir: Path, inner: dict) -> Path:
    """
    Write metadata.yaml atomically (a .tmp file renamed) and return its path.

    Parameters
    ----------
    bagdir : pathlib.Path
        The bag directory.
    inner : dict
        The ``rosbag2_bagfile_information`` mapping.
    """
    path = Path(bagdir, METADATA_FILE)
    tmp = path.with_name(METADATA_FILE + '.tmp')
    tmp.write_text(dump_yaml({TOP: inner}), encoding='utf-8')
    os.replace(tmp, path)
    return path


def load_metadata(bagdir: Path) -> dict:
    """Read and check a bag's metadata.yaml; return the inner mapping.

    Raises
    ------
    BagError
        Not YAML, not a rosbag2 metadata file, a key missing, another storage or rosbag2
        file compression.
    """
    path = bagdir / METADATA_FILE
    try:
        data = yaml.safe_load(path.read_text(encoding='utf-8'))
    except yaml.YAMLError as exc:
        raise BagError(f'{path} is not valid YAML: {exc}') from None
    except (OSError, UnicodeDecodeError) as exc:
        raise BagError(f'cannot read {path}: {exc}') from None
    if not isinstance(data, dict) or not isinstance(data.get(TOP), dict):
        raise BagError(f'{path} has no {TOP} mapping: not a rosbag2 metadata file')
    inner = data[TOP]
    for key in ('version', 'storage_identifier', 'relative_file_paths',
                'topics_with_message_count', 'message_count'):
        if key not in inner:
            raise BagError(f'{path} lacks {TOP}.{key}')
    if inner['storage_identifier'] != 'mcap':
        raise BagError(f'{bagdir} uses storage {inner["storage_identifier"]!r}; only mcap bags '
                       'are supported')
    if inner.get('compression_mode') not in (None, '', 'none'):
        raise BagError(f'{bagdir} uses rosbag2 {inner["compression_mode"]} compression '
                       f'({inner.get("compression_format")}); only uncompressed or MCAP chunk '
                       'compression is supported (ros2 bag convert can decompress it)')
    if not isinstance(inner['relative_file_paths'], list) or not inner['relative_file_paths']:
        raise BagError(f'{path} lists no storage files in relative_file_paths')
    if not isinstance(inner['topics_with_message_count'], list):
        raise BagError(f'{path}: topics_with_message_count is not a list')
    return inner


def distro_from(record: dict) -> str:
    """Return the ROS distro named in an MCAP 'rosbag2' metadata record ('' if none)."""
    text = record.get('serialized_metadata')
    if not text:
        return record.get('ROS_DISTRO', '')
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError:
        return ''
    return (data or {}).get('ros_distro', '') if isinstance(data, dict) else ''
