"""Parameter presets and the scaling rule that maps the paper's design to the hydraulic plant.

Preset ``paper``: the paper's numbers (Section 4) in its units, ``config/presets.yaml``.

Preset ``hydraulic``: derived from ``paper`` by one rule, for all nine controllers alike.
The paper designs in unit time, unit speed and unit input gain; the hydraulic rotation system
has f ~ 1e6 (rad/s^3)/A, speeds ~ 60 rad/s and a hydraulic natural frequency
``w_h = sqrt(4 beta D_m^2 / (V_r J_t))`` of a few hundred rad/s. Nondimensionalise

* time by ``sigma = sigma_fraction * w_h`` (1/s): the loop is sigma times faster than the
  paper's unit-time design (sigma_fraction = 0.1: the tracking loop, whose sliding dynamics
  ``s = 0`` have natural frequency sigma, stays a decade below the hydraulic resonance);
* speed by ``S`` (rad/s): the paper's speed unit read as 1 rad/s;
* the input by the nominal gain ``f_nominal`` ((rad/s^3)/A) of the plant.

Then, with ``e = x_d1 - x2_hat`` and every paper gain unchanged::

    s      = e + sigma int(e) + e'/sigma                    (Eq. 29)
    u0     = x''_d1 + sigma e' + sigma^2 e + S sigma^2 R(s/S) + e4_hat      (Eq. 42)
    e4_hat' = k sigma^3 s                                   (Eq. 43)
    f_hat' = -k (1 - k4) f_nom^2 / (S^2 sigma) u s          (Eq. 44, sound sign)
    observer gains beta_j sigma^j, bandwidths w sigma, errors normalised by S
    TD acceleration bound r S sigma^2, ADRC/PD gains k_p sigma^2, k_d sigma
    f_hat in [f_min, f_max] of the plant, f0 = f_nominal

With sigma = S = f_nominal = 1 these are the paper's formulas (tested). The discrete-time
quantities ``h`` (the controller period, 2 ms in both) and ``h0`` keep their values: they
belong to the sampling, not to the design time scale (h0 / h = 5 as in the paper). The plant
supplies f_nominal, f_min, f_max, the dead-zone estimates (exact: delta_hat = delta), i_max,
speed_max (the setpoint clamp) and the output limits ``u_max = min(i_max - delta_r, x_vmax /
k_v)``, ``u_min = max(i_min - delta_l, -x_vmax / k_v)`` so the compensated current and the
spool stay inside their ranges.
"""

import math
import os

_CONFIG = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'config',
                       'presets.yaml')
_cache = {}


class PresetError(ValueError):
    """The preset name is unknown, the presets file is bad, or the plant lacks a scale."""

    def __init__(self, message, field='', source=''):
        super().__init__(message if not source else '%s [%s]' % (message, source))
        self.field = field
        self.source = source


def presets_path():
    """Path of ``presets.yaml`` (source tree or installed share directory)."""
    if os.path.exists(_CONFIG):
        return _CONFIG
    try:
        from ament_index_python.packages import get_package_share_directory
        return os.path.join(get_package_share_directory('roofbolter_control'), 'config',
                            'presets.yaml')
    except Exception:  # noqa: B902 - any failure means: not installed either
        return _CONFIG


def load_presets(path=None):
    """Return the parsed presets file (cached)."""
    path = path or presets_path()
    if path not in _cache:
        from roofbolter_plant._yamlio import load_yaml   # the project's one YAML 1.2 reader

        data = load_yaml(path, PresetError)
        if not isinstance(data, dict) or not isinstance(data.get('paper'), dict) \
                or not all(isinstance(v, dict) for v in data['paper'].values()) \
                or not isinstance(data.get('hydraulic_rule'), dict):
            raise PresetError("presets file needs mappings 'paper' (of sections) and "
                              "'hydraulic_rule'", source=path)
        _cache[path] = data
    return _cache[path]


def paper_params(name=None):
    """All paper parameters merged into one dict (or only those controller ``name`` takes)."""
    data = load_presets()['paper']
    merged = {}
    for section in data.values():
        merged.update(section)
    if name is None:
        return merged
    from roofbolter_control.controllers import controller_class
    return {k: merged[k] for k in controller_class(name).param_names()}


def _plant_dict(plant):
    if plant is None:
        try:
            from roofbolter_plant.hydraulics import load_params
        except ImportError as err:
            raise PresetError("preset 'hydraulic' needs a plant configuration: pass plant= "
                              '(roofbolter_plant is not importable: %s)' % err)
        plant = load_params()
    if isinstance(plant, dict):
        return dict(plant)
    if hasattr(plant, 'as_dict'):
        return dict(plant.as_dict())
    return {k: getattr(plant, k) for k in dir(plant) if not k.startswith('_')}


def natural_frequency(plant):
    """Return the hydraulic natural frequency ``sqrt(4 beta D_m^2 / (V_r J_t))`` (rad/s).

    The plant's ``w_h`` entry is used when given.
    """
    if plant.get('w_h') is not None:
        return float(plant['w_h'])
    try:
        return math.sqrt(4.0 * plant['beta'] * plant['D_m'] ** 2 / (plant['V_r'] * plant['J_t']))
    except KeyError as err:
        raise PresetError('plant configuration lacks %s (needed for w_h)' % err)


def scales_from_plant(plant=None, rule=None):
    """Return the inputs of the scaling rule from a plant configuration.

    ``plant``: dict or HydraulicParams (None: the plant package's default).

    Returns a dict: sigma (1/s), speed_scale (rad/s), w_h (rad/s), f_nominal, f_min, f_max
    ((rad/s^3)/A), i_max, delta_l_hat, delta_r_hat, u_min, u_max (A), setpoint_max (rad/s).
    """
    p = _plant_dict(plant)
    rule = dict(load_presets()['hydraulic_rule'], **(rule or {}))
    for key in ('f_nominal', 'f_min', 'f_max', 'i_max', 'delta_l', 'delta_r', 'speed_max'):
        if p.get(key) is None:
            raise PresetError('plant configuration lacks %r (needed by the scaling rule)'
                              % key)
    w_h = natural_frequency(p)
    i_max = float(p['i_max'])
    i_min = float(p['i_min']) if p.get('i_min') is not None else -i_max
    d_l = float(p['delta_l'])
    d_r = float(p['delta_r'])
    u_max = i_max - d_r
    u_min = i_min - d_l
    if p.get('x_vmax') and p.get('k_v'):
        u_max = min(u_max, p['x_vmax'] / p['k_v'])
        u_min = max(u_min, -p['x_vmax'] / p['k_v'])
    return {
        'sigma': float(rule['sigma_fraction']) * w_h,
        'speed_scale': float(rule['speed_scale_fraction']) * float(p['speed_max']),
        'w_h': w_h,
        'f_nominal': float(p['f_nominal']),
        'f_min': float(p['f_min']),
        'f_max': float(p['f_max']),
        'i_max': max(i_max, -i_min),
        'delta_l_hat': d_l,
        'delta_r_hat': d_r,
        'u_min': u_min,
        'u_max': u_max,
        'setpoint_max': float(p['speed_max']),
    }


def hydraulic_params(name=None, plant=None, rule=None):
    """Return the ``hydraulic`` preset: the paper parameters with the plant's scales."""
    p = paper_params()
    sc = scales_from_plant(plant, rule)
    sc.pop('w_h')
    p.update(sc)
    rule = dict(load_presets()['hydraulic_rule'], **(rule or {}))
    p.update(rule.get('overrides') or {})
    p['ineso_error_scale'] = float(rule['ineso_error_scale']) / p['speed_scale']
    if name is None:
        return p
    from roofbolter_control.controllers import controller_class
    return {k: p[k] for k in controller_class(name).param_names()}


def preset_params(name, preset='hydraulic', plant=None):
    """Parameters of controller ``name`` in ``preset`` ('paper' or 'hydraulic')."""
    if preset == 'paper':
        return paper_params(name)
    if preset == 'hydraulic':
        return hydraulic_params(name, plant)
    raise PresetError("unknown preset %r; valid: 'paper', 'hydraulic'" % (preset,))


PRESETS = ('hydraulic', 'paper')
"""The preset names."""


PAPER_ON_HYDRAULIC = (
    "preset 'paper' is the paper's gains in its units (sigma = S = f_nominal = 1 (rad/s^3)/A); "
    'on the hydraulic plant (f ~ 7e6) it clips u 93-100 % of the steps (MEAE 25-42 rad/s): '
    "use preset 'hydraulic'")


def preset_departures(preset):
    """Return ``[(name, reason)]``: every value of ``preset`` that is not the paper's printed one.

    Read from ``presets.yaml`` (``paper_departures``; for 'hydraulic' those not overridden by
    the rule, then ``hydraulic_departures``).
    """
    data = load_presets()
    paper = list((data.get('paper_departures') or {}).items())
    if preset == 'paper':
        return paper
    if preset == 'hydraulic':
        hyd = data.get('hydraulic_departures') or {}
        return [(k, v) for k, v in paper if k not in hyd] + list(hyd.items())
    raise PresetError("unknown preset %r; valid: 'paper', 'hydraulic'" % (preset,))


def preset_banner(preset, force=False):
    """Return the lines to print at start: the preset and each of its departures, by name."""
    deps = preset_departures(preset)
    lines = ["preset %r: the paper's printed values except %d departures:" % (preset, len(deps))]
    lines += ['  %s: %s' % (name, reason) for name, reason in deps]
    if force and preset == 'paper':
        lines.append('  forced onto the hydraulic plant: %s'
                     % PAPER_ON_HYDRAULIC.split(': use')[0])
    return lines


def check_preset_for_model(preset, model, force=False):
    """Refuse a preset on a plant model it cannot drive.

    ``preset`` 'paper' on ``model`` 'hydraulic' raises :class:`PresetError` (one line) unless
    ``force``; 'hydraulic' on 'reduced' always raises (its scaling needs the hydraulic plant's
    w_h and gain).
    """
    if preset not in PRESETS:
        raise PresetError("unknown preset %r; valid: 'paper', 'hydraulic'" % (preset,))
    if model not in ('hydraulic', 'reduced'):
        raise PresetError("unknown plant model %r; valid: 'hydraulic', 'reduced'" % (model,))
    if preset == 'paper' and model == 'hydraulic' and not force:
        raise PresetError(PAPER_ON_HYDRAULIC)
    if preset == 'hydraulic' and model == 'reduced':
        raise PresetError("preset 'hydraulic' cannot drive the reduced model Eq. 11 in paper "
                          "units: use preset 'paper'")


def scaled_gains(params):
    """Return the SI gains a parameter dict implies (reports; the controllers do the same).

    Keys: TD acceleration bound (rad/s^3), INESO base bandwidth and lambda bound, LESO/NESO
    and ILESO injection gains, e4_hat and f_hat rates, ADRC/PD gains.
    """
    sig = params['sigma']
    S = params['speed_scale']
    fn = params['f_nominal']
    g = {'sigma': sig, 'S': S, 'f_nominal': fn,
         'td_r': params['r'] * S * sig ** 2,
         'u0_scale': S * sig ** 2}
    if 'w01' in params:
        from roofbolter_control.observers import ineso_bounds
        w, lam, wmax = ineso_bounds(params['w01'], params['k1'], params['k2'], params['k3'],
                                    sig, params['h'], int(params['observer_substeps']),
                                    params['observer_method'],
                                    lambda_max=params.get('lambda_max'),
                                    bandwidth_max=params.get('ineso_bandwidth_max'))
        g.update({'ineso_w': w, 'ineso_lambda_max': lam,
                  'ineso_beta': (3 * w, 3 * w * w, w ** 3),
                  'ineso_bandwidth_max': wmax,
                  'ineso_error_scale': params.get('ineso_error_scale', 1.0) * S})
    if 'beta01' in params:
        g['leso_beta'] = (params['beta01'] * sig, params['beta02'] * sig ** 2,
                          params['beta03'] * sig ** 3)
    if 'w0_ileso' in params:
        w = params['w0_ileso'] * sig
        g['ileso_l'] = (4 * w, 6 * w ** 2, 4 * w ** 3, w ** 4)
    if 'k' in params:
        g['e4_rate'] = params['k'] * sig ** 3
        g['f_rate'] = params['k'] * (1 - params['k4']) * fn * fn / (S * S * sig)
    if 'k21' in params:
        g['gamma_rate'] = params['k21'] * sig ** 3
        g['f_rate'] = params['k21'] * fn * fn / (S * S * sig)
    if 'k31' in params:
        g['adrc_kp'] = params['k31'] * sig ** 2
        g['adrc_kd'] = params['k32'] * sig
    if 'kp' in params:
        g['pd_kp'] = params['kp'] * sig ** 2
        g['pd_kd'] = params['kd'] * sig
    return g
