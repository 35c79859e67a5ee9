"""Tests of roofbolter_ros.yamlio: the YAML 1.2 loader, its limits, and parse_value."""

import math
import os

import pytest
from roofbolter_ros import yamlio as _yamlio
from roofbolter_ros.yamlio import load_yaml
from roofbolter_ros.yamlio import parse_value


class _FieldError(ValueError):
    """An error class as the loaders pass it (message, field, source), as the plant's."""

    def __init__(self, message, field='', source=''):
        super().__init__(message if not source else '%s [%s]' % (message, source))
        self.field = field
        self.source = source


class ScenarioError(_FieldError):
    """Stands for the plant's ScenarioError."""


class ParameterError(_FieldError):
    """Stands for the plant's ParameterError."""


@pytest.mark.parametrize('text, value', [
    ('1e-3', 0.001), ('21.9e6', 21.9e6), ('3', 3), ('-7', -7), ('+3', 3), ('3.0', 3.0),
    ('.5', 0.5), ('1.', 1.0), ('0o17', 15), ('0x1f', 31), ('0755', 755),
    ('true', True), ('False', False), ('', None), ('null', None), ('~', None),
    ('yes', 'yes'), ('on', 'on'), ('1_000', '1_000'), ('1:30', '1:30'),
    ('2024-01-01', '2024-01-01'), ('a: b', 'a: b'), ('[1, 2]', '[1, 2]'), (' 4 ', 4),
    ('smc_ineso', 'smc_ineso'),
])
def test_parse_value_types_a_plain_value_by_the_yaml_1_2_core_schema(text, value):
    parsed = parse_value(text)
    assert parsed == value and type(parsed) is type(value)


def test_parse_value_keeps_non_finite_values_for_the_caller_to_refuse():
    assert parse_value('.inf') == math.inf and parse_value('-.Inf') == -math.inf
    assert math.isnan(parse_value('.nan'))
    assert parse_value('1e400') == math.inf


def test_parse_value_refuses_an_integer_too_long_to_convert():
    with pytest.raises(ValueError, match='longer than 100 digits'):
        parse_value('9' * 5000)


def test_a_file_is_typed_like_parse_value(tmp_path):
    path = tmp_path / 'a.yaml'
    path.write_text('a: 1e-3\nb: 0755\nc: yes\nd: 2024-01-01\ne: [0x10, .inf, ~]\n'
                    'yes: no\n')
    assert load_yaml(path, ScenarioError) == {
        'a': 0.001, 'b': 755, 'c': 'yes', 'd': '2024-01-01', 'e': [16, math.inf, None],
        'yes': 'no'}


def _error(path, error_class=ScenarioError):
    with pytest.raises(error_class) as info:
        load_yaml(path, error_class)
    assert info.value.source == str(path)
    assert str(path) in str(info.value) and '\n' not in str(info.value)
    return str(info.value)


def test_a_file_over_the_size_limit_is_refused_before_it_is_read(tmp_path):
    path = tmp_path / 'big.yaml'
    with open(path, 'wb') as f:
        f.truncate(50 * 2**20)          # 50 MiB, sparse: refused from its size alone
    assert 'file too large: 52428800 bytes (limit 1048576)' in _error(path)
    path.write_text('#' * (_yamlio.MAX_BYTES - 1) + '\n')
    assert load_yaml(path, ScenarioError) is None     # exactly at the limit: read


def test_undecodable_bytes_are_named_with_their_offset(tmp_path):
    path = tmp_path / 'bin.yaml'
    path.write_bytes(b'a: 1\nb: \xff\xfe\n')
    assert 'not UTF-8 text: byte 0xff at offset 8 (line 2)' in _error(path, ParameterError)


def test_nesting_deeper_than_the_limit_is_refused(tmp_path):
    path = tmp_path / 'deep.yaml'
    depth = _yamlio.MAX_DEPTH
    path.write_text('[' * depth + ']' * depth)
    assert load_yaml(path, ScenarioError) == eval('[' * depth + ']' * depth)
    path.write_text('[' * (depth + 1) + ']' * (depth + 1))
    assert 'nested deeper than 32 levels' in _error(path)
    path.write_text('[' * 100000 + ']' * 100000)
    assert 'nest' in _error(path)


def test_too_many_nodes_are_refused(tmp_path):
    path = tmp_path / 'wide.yaml'
    path.write_text('[' + ', '.join(['1'] * _yamlio.MAX_NODES) + ']')
    assert 'more than 10000 nodes' in _error(path)


def test_aliases_duplicate_keys_and_long_integers_are_refused(tmp_path):
    path = tmp_path / 'x.yaml'
    path.write_text('a: &x [1, 2]\nb: *x\n')
    assert 'aliases (*x) are not supported' in _error(path)
    path.write_text('a: 1\na: 2\n')
    assert "duplicate key 'a'" in _error(path)
    path.write_text('a: %s\n' % ('1' * 5000))
    assert 'integer longer than 100 digits' in _error(path)
    path.write_text('? [1, 2]\n: 3\n')
    assert 'found a list as a key' in _error(path)


def test_unreadable_and_special_files_are_refused(tmp_path):
    assert 'No such file' in _error(tmp_path / 'missing.yaml')
    assert 'not a regular file' in _error(tmp_path)
    fifo = tmp_path / 'fifo.yaml'
    os.mkfifo(fifo)                     # opening it would block: refused from its type
    assert 'not a regular file' in _error(fifo)


def test_malformed_yaml_and_control_characters_give_the_position(tmp_path):
    path = tmp_path / 'x.yaml'
    path.write_text('a: [1, 2\nb: 3\n')
    assert 'malformed YAML at line' in _error(path)
    path.write_text('a: 1\n---\nb: 2\n')
    assert 'malformed YAML' in _error(path)
    path.write_bytes(b'a: "\x00"\n')
    assert 'malformed YAML' in _error(path)


@pytest.mark.parametrize('value, reason', [
    (1e300, r'must be within \+-1e\+12 s, got 1e\+300'), (math.inf, 'must be finite'),
    (10**400, 'must be finite'), ('1', 'must be a number'), (True, 'must be a number'),
])
def test_check_number_refuses_non_finite_huge_and_non_numbers(value, reason):
    with pytest.raises(ScenarioError, match=reason) as info:
        _yamlio.check_number(value, 'x.y', ScenarioError, 's')
    assert info.value.field == 'x.y'
