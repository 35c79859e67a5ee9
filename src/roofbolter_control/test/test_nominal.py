"""The nominal (design) plant of the control core (nominal.py), without the plant package."""

import math

import pytest

from roofbolter_control.errors import NominalPlantError
from roofbolter_control.factory import make_controller
from roofbolter_control.nominal import default_path
from roofbolter_control.nominal import NominalPlant
from roofbolter_control.presets import scales_from_plant

FIELDS = {'f_nominal': 7.3e6, 'f_min': 2.15e6, 'f_max': 1.26e7, 'i_max': 1.0, 'delta_l': -0.1,
          'delta_r': 0.12, 'speed_max': 73.3, 'beta': 8.0e8, 'D_m': 2.8647889756541162e-5,
          'V_r': 1.2e-3, 'J_t': 0.03, 'x_vmax': 2.2e-3, 'k_v': 2.5e-3}


def test_the_default_is_read_from_the_design_plant_file_without_the_plant_package():
    p = NominalPlant.default()
    assert default_path().endswith('roofbolter_plant/config/hydraulics.yaml')
    assert p.f_nominal == 7.30e6 and p.speed_max == 73.3 and p.i_min == -1.0
    assert (p.delta_l, p.delta_r, p.k_v, p.x_vmax) == (-0.10, 0.12, 2.5e-3, 2.2e-3)
    assert NominalPlant.default() is p                                   # cached


def test_natural_frequency_is_eq_w_h_or_the_given_value():
    p = NominalPlant(**FIELDS)
    w = math.sqrt(4.0 * 8.0e8 * 2.8647889756541162e-5 ** 2 / (1.2e-3 * 0.03))
    assert p.natural_frequency == w
    assert 270.0 < w < 271.0                                            # hydraulics.yaml: 270
    assert NominalPlant(**dict(FIELDS, w_h=100.0)).natural_frequency == 100.0
    assert scales_from_plant(p)['sigma'] == 0.5 * w


def test_from_mapping_takes_a_dict_an_object_or_a_nominal_plant_and_ignores_extra_fields():
    p = NominalPlant.from_mapping(dict(FIELDS, C_d=0.61, substeps=10))
    assert p == NominalPlant(**FIELDS)
    assert NominalPlant.from_mapping(p) is p

    class Params:

        def as_dict(self):
            return dict(FIELDS, rho=870.0)
    assert NominalPlant.from_mapping(Params()) == p
    obj = type('Obj', (), dict(FIELDS))()
    assert NominalPlant.from_mapping(obj) == p
    assert p.current_min == -1.0 and NominalPlant(**dict(FIELDS, i_min=-0.5)).current_min == -0.5


@pytest.mark.parametrize('change, message', [
    ({'f_nominal': None}, "lacks 'f_nominal'"),
    ({'speed_max': -1.0}, 'speed_max: must be > 0'),
    ({'f_min': math.nan}, 'f_min: must be a finite number'),
    ({'i_max': True}, 'i_max: must be a finite number'),
    ({'beta': None}, 'lacks w_h or beta'),
])
def test_a_bad_nominal_plant_is_a_one_line_nominal_plant_error(change, message):
    data = dict(FIELDS, **change)
    with pytest.raises(NominalPlantError, match=message) as info:
        NominalPlant.from_mapping(data, source='design.yaml')
    assert '[design.yaml]' in str(info.value) and '\n' not in str(info.value)
    with pytest.raises(NominalPlantError):
        NominalPlant.from_mapping('not a mapping')


def test_load_reads_a_file_and_names_it_in_errors(tmp_path):
    good = tmp_path / 'plant.yaml'
    good.write_text(''.join('%s: %r\n' % kv for kv in dict(FIELDS, extra=1.0).items()))
    assert NominalPlant.load(str(good)) == NominalPlant(**FIELDS)
    bad = tmp_path / 'bad.yaml'
    bad.write_text('f_nominal: 1.0\n')
    with pytest.raises(NominalPlantError, match=r'bad\.yaml'):
        NominalPlant.load(str(bad))
    with pytest.raises(NominalPlantError, match=r'missing\.yaml'):
        NominalPlant.load(str(tmp_path / 'missing.yaml'))


def test_a_controller_designed_from_a_dict_equals_one_from_the_nominal_plant():
    p = NominalPlant(**FIELDS)
    a = make_controller('smc_ineso', plant=p)
    b = make_controller('smc_ineso', plant=dict(FIELDS))
    assert a.params == b.params
    assert a.params['setpoint_max'] == 73.3 and a.params['f_nominal'] == 7.3e6
    assert a.params['u_max'] == min(1.0 - 0.12, 2.2e-3 / 2.5e-3)
