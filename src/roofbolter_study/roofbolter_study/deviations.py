"""Measurements behind DEVIATIONS.md (prints tables; asserts nothing).

``python -m roofbolter_study.deviations [NAME ...]`` runs the named studies (default: all)
and prints each as a Markdown table. Every study is a plain function returning rows
(``head, rows``); ``test/test_deviations.py`` runs the small ones.

Details: docs/modules.md, ``roofbolter_study.deviations``.
"""

import math
import sys
from typing import Any, Dict, List, Optional, Sequence, TextIO, Tuple, TYPE_CHECKING

import numpy as np

from roofbolter_control.factory import make_controller
from roofbolter_control.observers import ObserverDivergenceError
from roofbolter_control.registry import CONTROLLERS
from roofbolter_control.transition import TrackingDifferentiator
from roofbolter_study import batch
from roofbolter_study.reduced_loop import run_closed_loop

if TYPE_CHECKING:
    from roofbolter_plant.scenario import Scenario

#: What a study returns: the table's head and its rows (cells, printed with ``str``).
Table = Tuple[Tuple[str, ...], List[Tuple[Any, ...]]]

#: What a set-up run returns: (result dict of numpy arrays, indices dict), or (None, the
#: error text) when the run failed.
Outcome = Tuple[Any, Any]


def reduced_setpoint(t: float) -> float:
    """
    Setpoint of the ``reduced`` set-up (paper units).

    Parameters
    ----------
    t : float
        Time (s).

    Returns
    -------
    float
        The setpoint (the paper's speed unit).
    """
    return 0.0 if t < 0.5 else (5.0 if t < 8.0 else 3.0)


def reduced_gamma(t: float) -> float:
    """
    Total disturbance of the ``reduced`` set-up (paper units).

    Parameters
    ----------
    t : float
        Time (s).

    Returns
    -------
    float
        gamma (the paper's speed unit per s^2).
    """
    return -2.0 if t < 5.0 else -4.0


def run_reduced(name: str, params: Optional[Dict[str, Any]] = None, t_end: float = 12.0,
                f: float = 1.2) -> Outcome:
    """
    Run the ``reduced`` set-up; returns (result, indices) or (None, error text).

    Parameters
    ----------
    name : str
        Controller name.
    params : dict or None
        Parameters replacing the ``paper`` preset's.
    t_end : float
        Run length (s).
    f : float
        Input gain of Eq. 11 (paper units).

    Returns
    -------
    tuple
        (result of :func:`~roofbolter_study.reduced_loop.run_closed_loop`, indices of
        :func:`~roofbolter_study.batch.indices`), or (None, error text) when it failed.
    """
    from roofbolter_plant.reduced import ReducedPlant

    c = make_controller(name, params, preset='paper')
    plant = ReducedPlant(f=f, gamma=reduced_gamma)
    steps = int(round(t_end / 0.002))
    try:
        r = run_closed_loop(c, plant, reduced_setpoint, steps, 0.002)
    except (ObserverDivergenceError, OverflowError, ValueError) as err:
        return None, '%s: %s' % (type(err).__name__, err)
    if c.divergences:           # the core reset itself after a failed step: the run failed
        return None, c.divergence
    return r, batch.indices(r)


_scenario_cache: Dict[str, 'Scenario'] = {}


def default_scenario(name: str = 'default') -> 'Scenario':
    """
    Return the packaged scenario ``name`` (loaded once).

    Parameters
    ----------
    name : str
        A packaged scenario name.

    Returns
    -------
    Scenario
        The scenario (the same object on every call).
    """
    from roofbolter_plant.scenario import Scenario

    if name not in _scenario_cache:
        _scenario_cache[name] = Scenario.load(name)
    return _scenario_cache[name]


#: Controller components the studies read besides the batch's (f_hat range, k4_form).
SIGNALS = ('f_hat', 'e4_hat', 'x4_hat')


def run_scenario(name: str, scn: 'Scenario', preset: str = 'hydraulic',
                 params: Optional[Dict[str, Any]] = None) -> Outcome:
    """
    Run ``name`` on the Scenario ``scn``; returns (result, indices) or (None, error text).

    Parameters
    ----------
    name : str
        Controller name.
    scn : Scenario
        The scenario.
    preset : str
        'hydraulic' or 'paper'.
    params : dict or None
        Parameters replacing the preset's.

    Returns
    -------
    tuple
        (result of :func:`~roofbolter_study.batch.run_in_process`, its indices), or (None,
        error text) when the run diverged.
    """
    try:
        r = batch.run_in_process(name, scn, preset=preset, params=params, signals=SIGNALS)
    except (ObserverDivergenceError, OverflowError) as err:
        return None, '%s: %s' % (type(err).__name__, err)
    why = batch.not_answered(r)
    if why:                     # the core reset itself after a failed step: the run failed
        return None, r['divergence'] or why
    return r, batch.indices(r)


def run_hydraulic(name: str, params: Optional[Dict[str, Any]] = None,
                  scenario: str = 'default') -> Outcome:
    """
    Run the ``hydraulic`` set-up; returns (result, indices) or (None, error text).

    Parameters
    ----------
    name : str
        Controller name.
    params : dict or None
        Parameters replacing the ``hydraulic`` preset's.
    scenario : str
        A packaged scenario name.

    Returns
    -------
    tuple
        As :func:`run_scenario`.
    """
    return run_scenario(name, default_scenario(scenario), 'hydraulic', params)


def _row(label: str, r: Any, m: Any) -> Tuple[Any, ...]:
    if r is None:
        return (label, 'failed', m)
    sat = float(np.mean(r['saturated']))
    return (label, '%.3f' % m['MAAE'], '%.4f' % m['MEAE'], '%.3f' % sat,
            '%.3g..%.3g' % (np.nanmin(r['f_hat']), np.nanmax(r['f_hat']))
            if np.isfinite(r['f_hat']).any() else '-')


_HEAD = ('case', 'MAAE', 'MEAE', 'saturated', 'f_hat range')


def study_td_sign() -> Table:
    """Eq. 13 with and without sgn(y'): steps up and down, r = 1, h0 = 0.01, h = 2 ms."""
    rows: List[Tuple[Any, ...]] = []
    for literal in (False, True):
        for target in (10.0, -10.0):
            td = TrackingDifferentiator(1.0, 0.01, literal=literal)
            peak = 0.0
            for _ in range(10000):
                x1, _, _ = td.update(target, 0.002)
                peak = max(peak, abs(x1))
            rows.append(('literal' if literal else 'Han (default)', '%+g' % target,
                         '%.4g' % x1, '%.4g' % peak))
    return ('form', 'step', 'x_d1 at 20 s', 'max |x_d1|'), rows


def study_ineso_bound() -> Table:
    """Unbounded (literal) Eq. 17 versus the bounded default, both set-ups."""
    rows: List[Tuple[Any, ...]] = []
    for label, p in (('bounded (default)', None), ('literal_ineso', {'literal_ineso': True})):
        r, m = run_reduced('smc_ineso', p)
        rows.append(('reduced, ' + label,) + _row('', r, m)[1:])
        r, m = run_hydraulic('smc_ineso', p)
        rows.append(('hydraulic, ' + label,) + _row('', r, m)[1:])
    return _HEAD, rows


def study_k3() -> Table:
    """k3 = 3 k1 (Remark 1, Theorem 1) versus the printed k3 = 4."""
    rows: List[Tuple[Any, ...]] = []
    for k3 in (3.0, 4.0):
        r, m = run_hydraulic('smc_ineso', {'k3': k3})
        rows.append(_row('hydraulic, k3 = %g' % k3, r, m))
        r, m = run_reduced('smc_ineso', {'k3': k3})
        rows.append(_row('reduced, k3 = %g' % k3, r, m))
    return _HEAD, rows


def study_lambda_max() -> Table:
    """INESO bound lambda_max on the hydraulic plant (default e^3; base 2200/lambda_max rad/s)."""
    rows: List[Tuple[Any, ...]] = []
    for lam in (None, 7.389, 20.0, 100.0):
        r, m = run_hydraulic('smc_ineso', {'lambda_max': lam})
        rows.append(_row('lambda_max = %s' % ('default' if lam is None else lam), r, m))
    return _HEAD, rows


def study_adaptation() -> Table:
    """Eq. 44: printed sign, Lyapunov sign, Lyapunov sign normalised (default)."""
    rows: List[Tuple[Any, ...]] = []
    for form in ('normalized', 'lyapunov', 'literal'):
        r, m = run_reduced('smc_ineso', {'adaptation_form': form}, t_end=30.0)
        rows.append(_row('reduced 30 s, %s' % form, r, m))
    for form in ('normalized', 'lyapunov', 'literal'):
        r, m = run_hydraulic('smc_ineso', {'adaptation_form': form})
        rows.append(_row('hydraulic, %s' % form, r, m))
    r, m = run_hydraulic('smc_ineso_no_al')
    rows.append(_row('hydraulic, no adaptation (smc_ineso_no_al)', r, m))
    return _HEAD, rows


def study_observer_method() -> Table:
    """Semi-implicit observer step (default) versus the paper's explicit Euler at h."""
    rows: List[Tuple[Any, ...]] = []
    for name in ('smc_ineso', 'smc_ineso_leso', 'adrc'):
        for method, n in (('implicit', 1), ('euler', 1), ('euler', 4), ('euler', 16)):
            r, m = run_hydraulic(name, {'observer_method': method, 'observer_substeps': n})
            rows.append(_row('%s, %s x%d' % (name, method, n), r, m))
    return _HEAD, rows


def study_pd_gains() -> Table:
    """PD-ILESO: kd = 112 (printed 'k_i') versus kd = 2 sqrt(kp); ILESO bandwidth."""
    rows: List[Tuple[Any, ...]] = []
    for p in ({}, {'kd': 112.0}, {'w0_ileso': 25.0}):
        r, m = run_hydraulic('pd_ileso', p)
        rows.append(_row('hydraulic, %s' % (p or 'default (kd 6.32, w0 6)'), r, m))
    for p in ({}, {'kd': 2.0 * math.sqrt(10.0)}):
        r, m = run_reduced('pd_ileso', p)
        rows.append(_row('reduced, %s' % (p or 'default (kd 112, printed)'), r, m))
    return _HEAD, rows


def study_scaling() -> Table:
    """Sweep the hydraulic rule's two constants: sigma = c w_h and S = c_S speed_max."""
    from roofbolter_control.presets import scales_from_plant

    scn = default_scenario()
    rows: List[Tuple[Any, ...]] = []
    base = scales_from_plant(scn.params)
    for frac in (0.1, 0.3, 0.5, 0.7, 1.0):
        sig = frac * base['w_h']
        for name in CONTROLLERS:
            r, m = run_hydraulic(name, {'sigma': sig})
            rows.append(_row('sigma = %.1f w_h = %.0f 1/s, %s' % (frac, sig, name), r, m))
    for S in (1.0, 3.0, 7.33, 20.0, 73.3):
        for name in ('smc_ineso', 'smc_ineso_no_al'):
            r, m = run_hydraulic(name, {'speed_scale': S})
            rows.append(_row('S = %g rad/s, %s' % (S, name), r, m))
    return _HEAD, rows


def saturating_scenario() -> 'Scenario':
    """Windup test: an unreachable setpoint for 2 s, then 40 rad/s, 4 s, no noise.

    73 rad/s against a constant 250 N m (one stratum, no lag), where the fully open valve
    gives about 63 rad/s.

    Returns
    -------
    Scenario
        The scenario.
    """
    from roofbolter_plant.scenario import Scenario

    return Scenario.from_dict({
        'name': 'saturating', 'description': 'windup test (deviations.study_anti_windup)',
        'period': 0.002, 'duration': 4.0, 'seed': 1, 'noise_std': 0.0, 'feed_rate': 0.001,
        'load_model': {'base_torque': 250.0, 'strength_coefficient': 0.0,
                       'pressure_coefficient': 0.0, 'time_constant': 0.02},
        'initial': {'angle': 0.0, 'speed': 0.0, 'load_pressure': 0.0},
        'strata': [{'name': 'rock', 'thickness': 1.0, 'pressure': 0.0, 'strength': 0.0,
                    'setpoint': 73.0}],
        'setpoint_schedule': [{'time': 0.0, 'setpoint': 73.0},
                              {'time': 2.0, 'setpoint': 40.0}]})


def study_anti_windup() -> Table:
    """Conditional integration while u is clipped: saturate 2 s, then step down."""
    scn = saturating_scenario()
    rows: List[Tuple[Any, ...]] = []
    for name in ('smc_ineso', 'asmc', 'smc_ineso_no_al'):
        for aw in (True, False):
            r, _ = run_scenario(name, scn, params={'anti_windup': aw})
            after = r['t'] >= 2.0
            e = np.abs(r['e'][after])
            settle = r['t'][after][np.nonzero(e > 1.0)[0][-1]] - 2.0 if (e > 1.0).any() \
                else 0.0
            rows.append(('%s, anti_windup=%s' % (name, aw),
                         '%.3f' % float(np.mean(r['saturated'][~after])),
                         '%.2f' % e.max(), '%.3f' % settle))
    return ('case', 'saturated (t < 2 s)', 'max |e| after the step (rad/s)',
            'time to |e| < 1 rad/s (s)'), rows


def study_reaching_bound() -> Table:
    """exp(|s|^a) bounded (default) versus unbounded, at a large sliding variable."""
    from roofbolter_control.sliding import exponential_power_reaching

    rows: List[Tuple[Any, ...]] = []
    for s in (10.0, 400.0, 1e6):
        try:
            lit = '%.4g' % exponential_power_reaching(s, 0.5, 0.5, 0.5, 1.0 / 3.0, 0.5, None)
        except OverflowError as err:
            lit = 'OverflowError (%s)' % err
        bounded = exponential_power_reaching(s, 0.5, 0.5, 0.5, 1.0 / 3.0, 0.5)
        rows.append(('%g' % s, '%.4g' % bounded, lit))
    return ('s', 'R(s) bounded', 'R(s) literal'), rows


def study_all_controllers() -> Table:
    """Run the nine controllers on both set-ups with their defaults."""
    rows: List[Tuple[Any, ...]] = []
    for name in CONTROLLERS:
        r, m = run_hydraulic(name)
        rows.append(_row('hydraulic, ' + name, r, m))
    for name in CONTROLLERS:
        r, m = run_reduced(name)
        rows.append(_row('reduced, ' + name, r, m))
    return _HEAD, rows


#: Parameters that reproduce the defaults before issue 8 (INESO at its floor gain e with base
#: w01 sigma and error scale S; observer fed f_hat u) with today's code.
PREVIOUS_DEFAULTS = {'k4_form': 'paper', 'ineso_error_scale': 1.0, 'lambda_max': math.e,
                     'ineso_bandwidth_max': 1e12}


def _previous(name: str) -> Dict[str, Any]:
    from roofbolter_control.registry import controller_class
    names = controller_class(name).param_names()
    return {k: v for k, v in PREVIOUS_DEFAULTS.items() if k in names}


def _gain_pct(r: Dict[str, Any]) -> Tuple[str, str]:
    g = r['observer_gain']
    p5, p50, p95 = np.percentile(g, [5, 50, 95])
    return '%.2f / %.2f / %.2f' % (p5, p50, p95), '%.2f' % (p95 / p5)


def _ineso_row(label: str, params: Optional[Dict[str, Any]]) -> Tuple[Any, ...]:
    r, m = run_hydraulic('smc_ineso', params)
    if r is None:
        return (label, 'failed', m, '', '', '')
    pct, ratio = _gain_pct(r)
    return (label, '%.3f' % m['MAAE'], '%.4f' % m['MEAE'], '%.3f' % float(np.mean(r['saturated'])),
            pct, ratio)


def study_ineso_adaptive() -> Table:
    """INESO gain lambda01 on the hydraulic plant: previous bound, new bound, sweeps."""
    rows = [_ineso_row('previous default (floor e, base 810 rad/s, E = S)',
                       PREVIOUS_DEFAULTS),
            _ineso_row('previous bound, k4_form consistent',
                       dict(PREVIOUS_DEFAULTS, k4_form='consistent')),
            _ineso_row('new default (E = 0.1 rad/s, [e, e^3], <= 2200 rad/s)', None),
            _ineso_row('new bound, k4_form paper', {'k4_form': 'paper'})]
    S = 7.33
    for E in (7.33, 1.0, 0.3, 0.03):
        rows.append(_ineso_row('E = %g rad/s' % E, {'ineso_error_scale': E / S}))
    for lam in (2 * math.e, 8 * math.e, 16 * math.e):
        rows.append(_ineso_row('lambda_max = %.1f' % lam, {'lambda_max': lam}))
    for wmax in (1000.0, 1500.0, 3000.0):
        rows.append(_ineso_row('bandwidth_max = %g rad/s' % wmax,
                               {'ineso_bandwidth_max': wmax}))
    return ('case', 'MAAE', 'MEAE', 'saturated', 'lambda01 p5 / p50 / p95', 'p95 / p5'), rows


def run_paper(name: str, params: Optional[Dict[str, Any]] = None,
              noise: Optional[float] = None) -> Outcome:
    """
    Run scenario ``paper`` (preset paper); returns (result, indices) or (None, error).

    Parameters
    ----------
    name : str
        Controller name.
    params : dict or None
        Parameters replacing the ``paper`` preset's.
    noise : float or None
        Measurement noise std (the paper's speed unit) replacing the scenario's.

    Returns
    -------
    tuple
        As :func:`run_scenario`.
    """
    scn = default_scenario('paper')
    if noise is not None:
        scn = scn.replace(noise_std=noise)
    try:
        r = batch.run_in_process(name, scn, preset='paper', params=params, signals=SIGNALS)
    except (ObserverDivergenceError, OverflowError) as err:
        return None, '%s: %s' % (type(err).__name__, err)
    return r, batch.indices(r)


def study_k4_form() -> Table:
    """Observer input f_hat u (Eq. 16) or k4 f_hat u (consistent with Eq. 45), k4 swept."""
    rows: List[Tuple[Any, ...]] = []
    for form in ('paper', 'consistent'):
        for k4 in (0.8, 0.9, 0.99):
            p = {'k4_form': form, 'k4': k4}
            r, m = run_hydraulic('smc_ineso', p)
            late = slice(len(r['t']) // 8, None)
            ratio = np.median(r['e4_hat'][late] / r['x4_hat'][late])
            du = np.mean(np.abs(np.diff(r['u'][late])))
            rp, mp = run_paper('smc_ineso', p)
            dup = np.mean(np.abs(np.diff(rp['u'][late])))
            rows.append(('%s, k4 = %g' % (form, k4), '%.4f' % m['MEAE'], '%.3f' % m['MAAE'],
                         '%.3f' % ratio, '%.4f' % du, '%.4f' % mp['MEAE'], '%.4f' % dup))
    return ('case', 'hydraulic MEAE', 'hydraulic MAAE', 'median e4_hat / x4_hat (t > 2.5 s)',
            'hydraulic mean abs(du) (A)', 'paper MEAE', 'paper mean abs(du)'), rows


def study_paper_lambda() -> Table:
    """Scenario paper: the INESO bound lambda_max (base w01 = 6) against speed noise."""
    from roofbolter_study.noise_sweep import mean_setpoint

    mean = mean_setpoint(default_scenario('paper'))
    rows: List[Tuple[Any, ...]] = []
    for lam in (None, 500.0 / 18, 100.0 / 6, 10.0, 40.0 / 6):
        cells = ['automatic 500 / w01 = 83.3' if lam is None else '%.3g' % lam]
        for form in ('paper', 'consistent'):
            for level in (0.0, 0.001, 0.01):
                r, m = run_paper('smc_ineso', {'lambda_max': lam, 'k4_form': form},
                                 level * mean)
                cells.append('failed' if r is None else '%.4f / %.0f %%'
                             % (m['MEAE'], 100 * float(np.mean(r['saturated']))))
        rows.append(tuple(cells))
    return ('lambda_max', 'paper form, noise 0', '0.1 %', '1 %', 'consistent, noise 0',
            '0.1 %', '1 %'), rows


def study_defaults() -> Table:
    """All nine on the default scenario: the eight indices, previous and new defaults."""
    scn = default_scenario()
    rows: List[Tuple[Any, ...]] = []
    for label, prev in (('previous', True), ('new', False)):
        for name in CONTROLLERS:
            m = batch.indices(batch.run_in_process(name, scn,
                                                   params=_previous(name) if prev else None))
            rows.append(('%s, %s' % (label, name),) + tuple(
                '%.4f' % m[k] for k in batch.INDEX_KEYS) + ('%.1f %%' % (100 * m['clipped']),))
    return ('case',) + batch.INDEX_KEYS + ('u clipped',), rows


STUDIES = {
    'td_sign': study_td_sign,
    'ineso_bound': study_ineso_bound,
    'k3': study_k3,
    'lambda_max': study_lambda_max,
    'adaptation': study_adaptation,
    'observer_method': study_observer_method,
    'pd_gains': study_pd_gains,
    'scaling': study_scaling,
    'anti_windup': study_anti_windup,
    'reaching_bound': study_reaching_bound,
    'all_controllers': study_all_controllers,
    'ineso_adaptive': study_ineso_adaptive,
    'k4_form': study_k4_form,
    'paper_lambda': study_paper_lambda,
    'defaults': study_defaults,
}


def _cell(x: Any) -> str:
    """Return ``x`` as a Markdown table cell (pipes escaped)."""
    return str(x).replace('|', '\\|')


def print_table(head: Sequence[Any], rows: Sequence[Sequence[Any]],
                out: TextIO = sys.stdout) -> None:
    """
    Write ``head`` and ``rows`` to ``out`` as a Markdown table.

    Parameters
    ----------
    head : sequence
        The column titles.
    rows : sequence of sequence
        The rows' cells (written with ``str``, pipes escaped).
    out : file
        Where to write (default stdout, bound at import).
    """
    out.write('| ' + ' | '.join(_cell(x) for x in head) + ' |\n')
    out.write('|' + '---|' * len(head) + '\n')
    for row in rows:
        out.write('| ' + ' | '.join(_cell(x) for x in row) + ' |\n')


def main(argv: Optional[List[str]] = None) -> int:
    """
    Run the studies named in ``argv`` (default: all); exit status 0, 2 for an unknown one.

    Parameters
    ----------
    argv : list of str or None
        Study names (None: ``sys.argv[1:]``; empty: all).

    Returns
    -------
    int
        0, or 2 with one line ``deviations: error: ...`` for an unknown study.
    """
    names = (argv if argv is not None else sys.argv[1:]) or list(STUDIES)
    unknown = [n for n in names if n not in STUDIES]
    if unknown:
        print('deviations: error: unknown study %s; valid: %s'
              % (', '.join(map(repr, unknown)), ', '.join(STUDIES)), file=sys.stderr)
        return 2
    for name in names:
        study = STUDIES[name]
        print('\n### %s\n\n%s\n' % (name, (study.__doc__ or '').strip()))
        head, rows = study()
        print_table(head, rows)
        sys.stdout.flush()
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
