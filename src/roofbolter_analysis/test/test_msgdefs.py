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

"""Message definitions and RIHS01 type hashes as rosbag2 stores them."""

import pytest

from roofbolter_analysis import msgdefs
from roofbolter_analysis import topics as tp

RUN_TYPES = sorted({typ for _, typ, _ in tp.RUN_TOPICS})

# The RIHS01 hash of std_msgs/msg/Header in ROS 2 Jazzy (also in the installed Header.json).
HEADER_HASH = 'RIHS01_f49fb3ae2cf070f793645ff749683ac6b06203e41c891e17701b1cb597ce6a01'


def test_header_hash_cross_checked():
    assert msgdefs.installed_type_hash('std_msgs/msg/Header') == HEADER_HASH
    definition = msgdefs.message_definition('std_msgs/msg/Header')
    assert msgdefs.computed_type_hash('std_msgs/msg/Header', definition) == HEADER_HASH
    from rosbags.typesys import get_typestore
    from rosbags.typesys import Stores
    assert get_typestore(Stores.ROS2_JAZZY).hash_rihs01('std_msgs/msg/Header') == HEADER_HASH


@pytest.mark.parametrize('msgtype', RUN_TYPES)
def test_installed_and_computed_hashes_agree(msgtype):
    definition = msgdefs.message_definition(msgtype)
    installed = msgdefs.installed_type_hash(msgtype)
    assert installed and installed.startswith('RIHS01_')
    assert msgdefs.computed_type_hash(msgtype, definition) == installed
    assert msgdefs.type_hash(msgtype) == installed


@pytest.mark.parametrize('msgtype', ['rosgraph_msgs/msg/Clock',
                                     'rcl_interfaces/msg/ParameterEvent'])
def test_hashes_match_rosbags_jazzy_store(msgtype):
    from rosbags.typesys import get_typestore
    from rosbags.typesys import Stores
    assert get_typestore(Stores.ROS2_JAZZY).hash_rihs01(msgtype) == msgdefs.type_hash(msgtype)


def test_definition_layout_is_rosbag2s():
    text = msgdefs.message_definition(tp.PLANT_STATUS_TYPE)
    share = msgdefs.share_directory('roofbolter_msgs')
    own = (share / 'msg' / 'PlantStatus.msg').read_text()
    assert text.startswith(own)  # the .msg verbatim, comments included
    sep = '\n' + '=' * 80 + '\nMSG: '
    assert text.count(sep) == 2
    assert sep + 'std_msgs/Header\n' in text
    assert text.index('MSG: std_msgs/Header') < text.index('MSG: builtin_interfaces/Time')
    event = msgdefs.message_definition(tp.PARAMETER_EVENT_TYPE)
    names = [line[5:] for line in event.split('\n') if line.startswith('MSG: ')]
    assert names == ['builtin_interfaces/Time', 'rcl_interfaces/Parameter',
                     'rcl_interfaces/ParameterValue']


def test_unknown_type():
    with pytest.raises(msgdefs.DefinitionNotFound):
        msgdefs.message_definition('nope_msgs/msg/Nothing')
    with pytest.raises(msgdefs.DefinitionNotFound):
        msgdefs.split_type('not a type')


@pytest.mark.parametrize('msgtype', RUN_TYPES)
def test_run_types_have_leading_stamps(msgtype):
    assert msgdefs.leading_stamp(msgdefs.message_definition(msgtype))


def test_leading_stamp_rules():
    assert not msgdefs.leading_stamp(msgdefs.message_definition('std_msgs/msg/String'))
    assert msgdefs.leading_stamp('# c\nuint8 A = 1\nuint8 B=2\nstd_msgs/Header header\n')
    assert not msgdefs.leading_stamp('float64 x\nstd_msgs/Header header\n')


def test_read_stamp():
    cdr = b'\x00\x01\x00\x00' + (7).to_bytes(4, 'little') + (250).to_bytes(4, 'little')
    assert msgdefs.read_stamp_ns(cdr + b'rest') == 7_000_000_250
    big = b'\x00\x00\x00\x00' + (7).to_bytes(4, 'big') + (250).to_bytes(4, 'big')
    assert msgdefs.read_stamp_ns(big) == 7_000_000_250
    assert msgdefs.read_stamp_ns(b'\x00\x01') == 0


def test_the_step_field_follows_the_header_and_the_epoch():
    def index(name):
        return msgdefs.step_field_index(msgdefs.message_definition(f'roofbolter_msgs/msg/{name}'))
    assert index('RotationMeasurement') == 1 and index('ValveCommand') == 1   # uint64 epoch
    assert index('PlantTruth') == 0 and index('ControllerState') == 0
    assert index('PlantStatus') is None      # no step right after the header and 8-byte fields
    assert msgdefs.step_field_index('std_msgs/Header header\nstring s\nuint64 step\n') is None
