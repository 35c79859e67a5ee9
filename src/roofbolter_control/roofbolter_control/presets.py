"""Parameter presets and the scaling rule that maps the paper's design to the hydraulic plant.

Preset ``paper``: the paper's numbers (Section 4) in its units, ``config/presets.yaml``.

Preset ``hydraulic``: derived from ``paper`` by one rule, for all nine controllers alike.
The paper designs in unit time, unit speed and unit input gain; the hydraulic rotation system
has f ~ 1e6 (rad/s^3)/A, speeds ~ 60 rad/s and a hydraulic natural frequency
``w_h = sqrt(4 beta D_m^2 / (V_r J_t))`` of a few hundred rad/s; the rule nondimensionalises
time, speed and input by the plant's own scales and keeps every paper gain.

Details: docs/modules.md, ``roofbolter_control.presets``.
"""

import os
from typing import Any, cast, Dict, List, Optional, Tuple

from roofbolter_control import si
from roofbolter_control._yaml import load_yaml
from roofbolter_control.base import make_observer
from roofbolter_control.nominal import NominalPlant
from roofbolter_control.observers import ImprovedLinearESO
from roofbolter_control.observers import ImprovedNESO
from roofbolter_control.observers import LinearESO
from roofbolter_control.registry import controller_class

_CONFIG = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'config',
                       'presets.yaml')
_cache: Dict[str, Dict[str, Any]] = {}


class PresetError(ValueError):
    """
    The preset name is unknown, the presets file is bad, or the plant lacks a scale.

    Parameters
    ----------
    message : str
        What is wrong.
    field : str, optional
        The field at fault ('' if the preset as a whole is).
    source : str, optional
        The file the preset came from ('' if none).
    """

    def __init__(self, message: str, field: str = '', source: str = '') -> None:
        super().__init__(message if not source else '%s [%s]' % (message, source))
        self.field = field
        self.source = source


def presets_path() -> str:
    """Return the path of ``presets.yaml`` (source tree or installed share directory)."""
    if os.path.exists(_CONFIG):
        return _CONFIG
    try:
        from ament_index_python.packages import get_package_share_directory
        return os.path.join(get_package_share_directory('roofbolter_control'), 'config',
                            'presets.yaml')
    except Exception:  # noqa: B902 - any failure means: not installed either
        return _CONFIG


def load_presets(path: Optional[str] = None) -> Dict[str, Any]:
    """
    Return the parsed presets file (cached).

    Parameters
    ----------
    path : str or None
        The file; None: :func:`presets_path`.

    Returns
    -------
    dict
        The document: ``paper`` (sections of parameters), ``hydraulic_rule``, the departures.

    Raises
    ------
    PresetError
        The file cannot be read or lacks these mappings.
    """
    path = path or presets_path()
    if path not in _cache:
        data = load_yaml(path, PresetError)
        if not isinstance(data, dict) or not isinstance(data.get('paper'), dict) \
                or not all(isinstance(v, dict) for v in data['paper'].values()) \
                or not isinstance(data.get('hydraulic_rule'), dict):
            raise PresetError("presets file needs mappings 'paper' (of sections) and "
                              "'hydraulic_rule'", source=path)
        _cache[path] = data
    return _cache[path]


def paper_params(name: Optional[str] = None) -> Dict[str, Any]:
    """
    Return the ``paper`` preset: the paper's parameters (Section 4) in its units.

    Parameters
    ----------
    name : str or None
        A controller name: only the parameters it takes; None: all, merged into one dict.

    Returns
    -------
    dict
        Parameter name -> value.

    Raises
    ------
    UnknownControllerError
        ``name`` is not a controller.
    """
    data = load_presets()['paper']
    merged = {}
    for section in data.values():
        merged.update(section)
    if name is None:
        return merged
    return {k: merged[k] for k in controller_class(name).param_names()}


def nominal_plant(plant: Any = None) -> NominalPlant:
    """
    Return the nominal plant the hydraulic preset is designed from.

    Parameters
    ----------
    plant : NominalPlant, mapping, object or None
        A :class:`~roofbolter_control.nominal.NominalPlant`, a dict or an object with its
        fields (e.g. ``roofbolter_plant`` HydraulicParams); None: :meth:`NominalPlant.default`
        (the design plant file, read without the plant package).

    Returns
    -------
    NominalPlant
        The nominal plant.

    Raises
    ------
    NominalPlantError
        A field is missing or bad.
    """
    if plant is None:
        return NominalPlant.default()
    return NominalPlant.from_mapping(plant)


def scales_from_plant(plant: Any = None, rule: Optional[Dict[str, Any]] = None
                      ) -> Dict[str, float]:
    """
    Return the inputs of the scaling rule from a nominal plant.

    Parameters
    ----------
    plant : NominalPlant, mapping, object or None
        The nominal plant (see :func:`nominal_plant`; None: the default).
    rule : dict or None
        Entries replacing those of ``hydraulic_rule`` in presets.yaml.

    Returns
    -------
    dict
        sigma (1/s), speed_scale (rad/s), w_h (rad/s), f_nominal, f_min, f_max
        ((rad/s^3)/A), i_max, delta_l_hat, delta_r_hat, u_min, u_max (A), setpoint_max (rad/s).

    Raises
    ------
    NominalPlantError
        The plant lacks a field or has a bad one.
    """
    p = nominal_plant(plant)
    rule = dict(load_presets()['hydraulic_rule'], **(rule or {}))
    w_h = p.natural_frequency
    i_max = p.i_max
    i_min = p.current_min
    d_l = p.delta_l
    d_r = p.delta_r
    u_max = i_max - d_r
    u_min = i_min - d_l
    if p.x_vmax is not None and p.k_v is not None:
        u_max = min(u_max, p.x_vmax / p.k_v)
        u_min = max(u_min, -p.x_vmax / p.k_v)
    return {
        'sigma': float(rule['sigma_fraction']) * w_h,
        'speed_scale': float(rule['speed_scale_fraction']) * p.speed_max,
        'w_h': w_h,
        'f_nominal': p.f_nominal,
        'f_min': p.f_min,
        'f_max': p.f_max,
        'i_max': max(i_max, -i_min),
        'delta_l_hat': d_l,
        'delta_r_hat': d_r,
        'u_min': u_min,
        'u_max': u_max,
        'setpoint_max': p.speed_max,
    }


def hydraulic_params(name: Optional[str] = None, plant: Any = None,
                     rule: Optional[Dict[str, Any]] = None) -> Dict[str, Any]:
    """
    Return the ``hydraulic`` preset: the paper parameters with the nominal plant's scales.

    Parameters
    ----------
    name : str or None
        A controller name: only the parameters it takes; None: all.
    plant : NominalPlant, mapping, object or None
        The nominal plant (see :func:`nominal_plant`; None: the default).
    rule : dict or None
        Entries replacing those of ``hydraulic_rule`` in presets.yaml.

    Returns
    -------
    dict
        Parameter name -> value.

    Raises
    ------
    NominalPlantError
        The plant lacks a field or has a bad one.
    UnknownControllerError
        ``name`` is not a controller.
    """
    p = paper_params()
    sc = scales_from_plant(plant, rule)
    sc.pop('w_h')
    p.update(sc)
    rule = dict(load_presets()['hydraulic_rule'], **(rule or {}))
    p.update(rule.get('overrides') or {})
    p['ineso_error_scale'] = float(rule['ineso_error_scale']) / p['speed_scale']
    if name is None:
        return p
    return {k: p[k] for k in controller_class(name).param_names()}


def preset_params(name: str, preset: str = 'hydraulic', plant: Any = None) -> Dict[str, Any]:
    """
    Return the parameters of controller ``name`` in ``preset``.

    Parameters
    ----------
    name : str
        A controller name.
    preset : str
        'hydraulic' (scaled to ``plant``) or 'paper' (the paper's values, its units).
    plant : NominalPlant, mapping, object or None
        The nominal plant of the hydraulic preset (None: the default); unused by 'paper'.

    Returns
    -------
    dict
        Parameter name -> value, every parameter the controller takes.

    Raises
    ------
    PresetError
        ``preset`` is unknown.
    NominalPlantError
        The plant lacks a field or has a bad one.
    UnknownControllerError
        ``name`` is not a controller.
    """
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


def preset_departures(preset: str) -> List[Tuple[str, str]]:
    """
    Return every value of ``preset`` that is not the paper's printed one, with the reason.

    Read from ``presets.yaml`` (``paper_departures``; for 'hydraulic' those not overridden by
    the rule, then ``hydraulic_departures``).

    Parameters
    ----------
    preset : str
        'paper' or 'hydraulic'.

    Returns
    -------
    list of (str, str)
        ``(name, reason)`` pairs.

    Raises
    ------
    PresetError
        ``preset`` is unknown.
    """
    data = load_presets()
    paper = list((data.get('paper_departures') or {}).items())
    if preset == 'paper':
        return paper
    if preset == 'hydraulic':
        hyd = data.get('hydraulic_departures') or {}
        return [(k, v) for k, v in paper if k not in hyd] + list(hyd.items())
    raise PresetError("unknown preset %r; valid: 'paper', 'hydraulic'" % (preset,))


def preset_banner(preset: str, force: bool = False) -> List[str]:
    """
    Return the lines to print at start: the preset and each of its departures, by name.

    Parameters
    ----------
    preset : str
        'paper' or 'hydraulic'.
    force : bool
        The paper preset is forced onto the hydraulic plant (one more line says so).

    Returns
    -------
    list of str
        The lines.

    Raises
    ------
    PresetError
        ``preset`` is unknown.
    """
    deps = preset_departures(preset)
    lines = ["preset %r: the paper's printed values except %d departures:" % (preset, len(deps))]
    lines += ['  %s: %s' % (name, reason) for name, reason in deps]
    if force and preset == 'paper':
        lines.append('  forced onto the hydraulic plant: %s'
                     % PAPER_ON_HYDRAULIC.split(': use')[0])
    return lines


def check_preset_for_model(preset: str, model: str, force: bool = False) -> None:
    """
    Refuse a preset on a plant model it cannot drive.

    Parameters
    ----------
    preset : str
        'paper' or 'hydraulic'.
    model : str
        'hydraulic' (Eq. 1-6) or 'reduced' (Eq. 11 in paper units).
    force : bool
        Allow 'paper' on 'hydraulic'.

    Raises
    ------
    PresetError
        (one line) ``preset`` or ``model`` is unknown, 'paper' on 'hydraulic' without
        ``force``, or 'hydraulic' on 'reduced' (its scaling needs the hydraulic plant's w_h
        and gain).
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


def scaled_gains(params: Dict[str, Any]) -> Dict[str, Any]:
    """
    Return the SI gains a parameter dict implies, as the controllers build them.

    The formulas are the controllers' own (:mod:`roofbolter_control.si`, the observers of
    :mod:`roofbolter_control.observers` built by :func:`~roofbolter_control.base.
    make_observer`), so a report shows what runs.

    Parameters
    ----------
    params : dict
        A controller's parameters (or all of a preset's).

    Returns
    -------
    dict
        sigma (1/s), S (rad/s), f_nominal ((rad/s^3)/A), td_r (rad/s^3), u0_scale (rad/s^3);
        where the parameters exist: the INESO base bandwidth ineso_w (1/s), lambda bound,
        ineso_beta (1/s, 1/s^2, 1/s^3), ineso_bandwidth_max (rad/s), ineso_error_scale
        (rad/s); leso_beta (1/s, 1/s^2, 1/s^3); ileso_l (1/s .. 1/s^4); e4_rate and
        gamma_rate (1/s^3, magnitudes), f_rate; adrc_kp, pd_kp (1/s^2), adrc_kd, pd_kd (1/s).
    """
    sig = params['sigma']
    S = params['speed_scale']
    fn = params['f_nominal']
    g = {'sigma': sig, 'S': S, 'f_nominal': fn,
         'td_r': si.td_acceleration(params['r'], S, sig),
         'u0_scale': si.u0_scale(S, sig)}
    if 'w01' in params:
        oi = cast(ImprovedNESO, make_observer('ineso', params))
        g.update({'ineso_w': oi.w_base, 'ineso_lambda_max': oi.lambda_max,
                  'ineso_beta': (oi.b1, oi.b2, oi.b3), 'ineso_bandwidth_max': oi.bandwidth_max,
                  'ineso_error_scale': S * params['ineso_error_scale']})
    if 'beta01' in params:
        ol = cast(LinearESO, make_observer('leso', params))
        g['leso_beta'] = (ol.l1, ol.l2, ol.l3)
    if 'w0_ileso' in params:
        oil = cast(ImprovedLinearESO, make_observer('ileso', params))
        g['ileso_l'] = (oil.l1, oil.l2, oil.l3, oil.l4)
    if 'k' in params:
        g['e4_rate'] = si.e4_rate(params['k'], sig)
        g['f_rate'] = si.smc_f_rate(params['k'], params['k4'], fn, S, sig)
    if 'k21' in params:
        g['gamma_rate'] = -si.gamma_rate(params['k21'], sig)
        g['f_rate'] = si.asmc_f_rate(params['k21'], fn, S, sig)
    if 'k31' in params:
        g['adrc_kp'], g['adrc_kd'] = si.pd_gains(params['k31'], params['k32'], sig)
    if 'kp' in params:
        g['pd_kp'], g['pd_kd'] = si.pd_gains(params['kp'], params['kd'], sig)
    return g
