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

"""Synthetic bags for the tests, serialized with rosbags from the installed definitions."""

import numpy as np

from roofbolter_analysis import bag as bagmod

from roofbolter_analysis import msgdefs
from roofbolter_analysis import topics as tp
from roofbolter_analysis import writer as writermod

_STORES = {}


def store(*types):
    key = tuple(sorted(types))
    if key not in _STORES:
        decoder = bagmod.Decoder()
        for typ in types:
            decoder.add(typ, 'ros2msg', msgdefs.message_definition(typ))
        _STORES[key] = decoder._store
    return _STORES[key]


_DEFAULTS = {'bool': False, 'string': '', 'wstring': '', 'float32': 0.0, 'float64': 0.0}


def make(s, typ, **values):
    """Build a rosbags message of `typ` with every field not given set to its zero value."""
    fields = {}
    for name, (nodetype, detail) in s.fielddefs[typ][1]:
        if name in values:
            fields[name] = values[name]
        elif nodetype.name == 'BASE':
            fields[name] = _DEFAULTS.get(detail[0], 0)
        elif nodetype.name == 'NAME':
            fields[name] = make(s, detail)
        else:  # arrays and sequences
            fields[name] = [] if nodetype.name == 'SEQUENCE' else None
    return s.types[typ](**fields)


def serialize(s, typ, **values):
    return bytes(s.serialize_cdr(make(s, typ, **values), typ))


def _header(s, ns):
    t = s.types
    return t['std_msgs/msg/Header'](
        stamp=t['builtin_interfaces/msg/Time'](sec=ns // 1_000_000_000,
                                               nanosec=ns % 1_000_000_000),
        frame_id='')


def controller_state(s, step, ns, algorithm='smc_ineso', **values):
    return serialize(s, tp.CONTROLLER_STATE_TYPE, header=_header(s, ns), step=step,
                     algorithm=algorithm, **values)


def plant_truth(s, step, ns, **values):
    values.setdefault('time', ns / 1e9)
    values.setdefault('stratum', 'coal')
    return serialize(s, tp.PLANT_TRUTH_TYPE, header=_header(s, ns), step=step, **values)


def write_run_bag(path, t, x_d1, x2, u, current=None, algorithm='smc_ineso', x4_hat=None,
                  disturbance=None, x_d=None, with_state=True, with_truth=True,
                  truth_steps=None, x2_hat=None, x3_hat=None, acceleration=None):
    """Write a bag with ControllerState and PlantTruth per sample (t in s); return path."""
    s = store(tp.CONTROLLER_STATE_TYPE, tp.PLANT_TRUTH_TYPE)
    n = len(t)
    current = np.zeros(n) if current is None else current
    x4_hat = np.zeros(n) if x4_hat is None else x4_hat
    disturbance = np.zeros(n) if disturbance is None else disturbance
    x_d = x_d1 if x_d is None else x_d
    x2_hat = np.zeros(n) if x2_hat is None else x2_hat
    x3_hat = np.zeros(n) if x3_hat is None else x3_hat
    acceleration = np.zeros(n) if acceleration is None else acceleration
    with writermod.BagWriter(path) as w:
        hs = w.add_topic(tp.CONTROLLER_STATE, tp.CONTROLLER_STATE_TYPE) if with_state else None
        ht = w.add_topic(tp.PLANT_TRUTH, tp.PLANT_TRUTH_TYPE) if with_truth else None
        for k in range(n):
            ns = int(round(t[k] * 1e9))
            if hs is not None:
                w.write(hs, ns, controller_state(
                    s, k, ns, algorithm, x_d=float(x_d[k]), x_d1=float(x_d1[k]),
                    u=float(u[k]), current=float(current[k]), x4_hat=float(x4_hat[k]),
                    x2_hat=float(x2_hat[k]), x3_hat=float(x3_hat[k])))
            if ht is not None and (truth_steps is None or k in truth_steps):
                w.write(ht, ns, plant_truth(s, k, ns, time=float(t[k]), speed=float(x2[k]),
                                            total_disturbance=float(disturbance[k]),
                                            acceleration=float(acceleration[k])))
    return path
