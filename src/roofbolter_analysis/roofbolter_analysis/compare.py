"""The comparison report: all nine controllers on one scenario, through the node graph.

    compare [--scenario default] [--out reports/<time>] [--controllers a,b,...] [--seed N]

Each controller runs as its own full scenario (plant, controller and recorder processes,
lockstep, see :mod:`roofbolter_analysis.launcher`); the bags are scored offline. The report
directory holds

* ``runs/<controller>/``: each run's bag and node logs;
* ``tables.md`` (and ``tables.csv``, ``tables.json``): Tables 2-3 (Section 4.1: SMC-INESO
  against its five ablations) and Tables 4-5 (Section 4.2: against ASMC, ADRC, PD-ILESO),
  the best value of every column in bold;
* ``figures/``: Figs. 5-10 for Section 4.1 (``sec41_*``), Figs. 11-13 for Section 4.2
  (``sec42_*``) and the observers' disturbance estimates of INESO, LESO and NESO
  (``observers_*``);
* ``parameters.yaml``: the scenario, the plant parameters and every controller's gains as the
  nodes used them (the same function builds them);
* ``summary.md``: the ranking as measured: for every index which method is best, where
  SMC-INESO ranks, and whether the paper's ranking (SMC-INESO best everywhere) holds here.

No gain is tuned here: every controller gets its preset (``--preset``, default the
``hydraulic`` rule).
"""

import argparse
import json
import os
import sys
import time

SECTION_41 = ('smc_ineso_lss', 'smc_ineso_prl', 'smc_ineso_leso', 'smc_ineso_neso',
              'smc_ineso_no_al', 'smc_ineso')
SECTION_42 = ('asmc', 'adrc', 'pd_ileso', 'smc_ineso')
OBSERVERS = ('smc_ineso', 'smc_ineso_leso', 'smc_ineso_neso')
ALL = ('smc_ineso', 'smc_ineso_lss', 'smc_ineso_prl', 'smc_ineso_leso', 'smc_ineso_neso',
       'smc_ineso_no_al', 'asmc', 'adrc', 'pd_ileso')


def _yaml_value(v):
    if v is None:
        return 'null'
    if isinstance(v, bool):
        return 'true' if v else 'false'
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, (int,)):
        return str(v)
    return json.dumps(str(v))


def write_parameters(path, scenario, plant, controllers, preset, overrides=None):
    """
    Write the scenario, plant and controller parameters of a run or a report as YAML.

    ``overrides`` (dict name -> value) are the gains set on the command line, applied to
    every controller listed.
    """
    from roofbolter_control.controllers import make_controller
    lines = ["# Parameters of this comparison (SI units; gains in the paper's units, scaled "
             'by sigma and speed_scale)', 'scenario:',
             '  name: %s' % _yaml_value(scenario.name),
             '  source: %s' % _yaml_value(scenario.source),
             '  model: %s' % _yaml_value(scenario.model),
             '  period: %r' % scenario.period, '  total_steps: %d' % scenario.total_steps,
             '  duration: %r' % scenario.duration, '  noise_std: %r' % scenario.noise_std,
             '  seed: %d' % scenario.seed, 'plant:']
    for k, v in sorted(plant.as_dict().items()):
        lines.append('  %s: %s' % (k, _yaml_value(v)))
    lines.append('preset: %s' % _yaml_value(preset))
    lines.append('controllers:')
    for name in controllers:
        lines.append('  %s:' % name)
        params = make_controller(name, params=overrides, preset=preset, plant=plant).params
        for k, v in sorted(params.items()):
            lines.append('    %s: %s' % (k, _yaml_value(v)))
    with open(path, 'w') as f:
        f.write('\n'.join(lines) + '\n')


def _rank(runs, key, name):
    """Return the rank of run ``name`` on index ``key``: 1 + the runs strictly better."""
    mine = [r for r in runs if r.name == name][0].indices[key]
    return 1 + sum(r.indices[key] < mine for r in runs)


STARTUP = 0.5
"""Seconds after the start that the diagnostics leave out (the first setpoint step) (s)."""


def diagnose(run, f_nominal):
    """
    Return the figures that explain a run's indices (from its scored series).

    ``max_e_after``/``mean_e_after``: max and mean |e| (rad/s) after :data:`STARTUP` s;
    ``saturated``: share of steps with u clipped at its limits; ``x4_rms``: RMS of the
    observer's error x4_hat - x4 (rad/s^3) after start-up, where x4 = dx3/dt - f_hat u is
    what the observer of Eq. 16 estimates (f_hat = f_nominal for ADRC and PD-ILESO, which
    use f0); NaN for controllers without an extended state (ASMC); ``observer_gain``: the
    median after start-up of the observer's gain factor (lambda_01 of Eq. 17 for INESO, the
    fal slope for NESO, 1 for a linear observer).
    """
    import numpy as np
    s = run.series
    after = s['t'] >= s['t'][0] + STARTUP
    e = np.abs(s['e'][after])
    f_hat = np.where(np.isnan(s['f_hat']), f_nominal, s['f_hat'])
    x4 = s['jerk'] - f_hat * s['u']
    err = (s['x4_hat'] - x4)[after]
    return {'max_e_after': float(e.max()), 'mean_e_after': float(e.mean()),
            'saturated': float(np.mean(s['saturated'] > 0.5)),
            'x4_rms': float(np.sqrt(np.mean(err * err))) if np.all(np.isfinite(err))
            else float('nan'),
            'observer_gain': float(np.median(s['observer_gain'][after]))}


def diagnostics_table(runs, f_nominal):
    """Return the Markdown table of :func:`diagnose` for ``runs``."""
    out = ['| method | max abs(e) after %.1f s | mean abs(e) after %.1f s | u clipped | '
           'RMS x4_hat - x4 | observer gain (median) |' % (STARTUP, STARTUP),
           '| --- | ---: | ---: | ---: | ---: | ---: |']
    for r in runs:
        d = diagnose(r, f_nominal)
        out.append('| %s | %.3f rad/s | %.4f rad/s | %.1f %% | %.3g rad/s^3 | %.3g |'
                   % (r.label, d['max_e_after'], d['mean_e_after'], 100 * d['saturated'],
                      d['x4_rms'], d['observer_gain']))
    return '\n'.join(out) + '\n'


def summarize(groups, f_nominal=None):
    """Return the ranking text of the report (Markdown), from the measured indices only."""
    from roofbolter_analysis.scoring import INDICES
    out = ['# Ranking as measured', '']
    holds_everywhere = True
    for title, runs in groups:
        names = [r.name for r in runs]
        if 'smc_ineso' not in names:
            continue
        out.append('## %s' % title)
        out.append('')
        out.append('| index | best | SMC-INESO rank | SMC-INESO | best value |')
        out.append('| --- | --- | ---: | ---: | ---: |')
        lost = []
        for key in INDICES:
            best = min(runs, key=lambda r: r.indices[key])
            mine = [r for r in runs if r.name == 'smc_ineso'][0].indices[key]
            rank = _rank(runs, key, 'smc_ineso')
            if rank != 1:
                lost.append(key)
            out.append('| %s | %s | %d of %d | %.4g | %.4g |'
                       % (key, best.label, rank, len(runs), mine, best.indices[key]))
        out.append('')
        if lost:
            holds_everywhere = False
            out.append('SMC-INESO is not the best on %s here.' % ', '.join(lost))
        else:
            out.append('SMC-INESO is the best on all eight indices here, as in the paper.')
        out.append('')
    out.append("**The paper's ranking (SMC-INESO best on every index) %s on this scenario.**"
               % ('holds' if holds_everywhere else 'does not hold everywhere'))
    out.append('')
    if f_nominal is not None:
        seen, every = set(), []
        for _, runs in groups:
            every += [r for r in runs if r.name not in seen and not seen.add(r.name)]
        out.append('## What the indices are made of')
        out.append('')
        out.append(diagnostics_table(every, f_nominal))
        out.append('MAAE is the largest |e| of the whole run; where it is well above the '
                   'column "max abs(e) after %.1f s", it comes from the first setpoint step '
                   '(0 to 67 rad/s from rest). The input indices are dominated by the '
                   'steady current that holds the speed against the rock torque (0.75-0.80 '
                   'A), the same for every controller that tracks, so they differ in the '
                   'third decimal only. The observer gain column shows where INESO runs: '
                   'with alpha_1 < 0, lambda_01 = exp(k_1 |e_2|^alpha_1) is largest when '
                   'the observer error is smallest, so at the noise level it sits at its '
                   'bound lambda_max and INESO works as a linear observer with all three '
                   'poles at lambda_max w_01 sigma (see DEVIATIONS.md of roofbolter_control '
                   'for lambda_max and the MEAE it gives).' % STARTUP)
        out.append('')
    return '\n'.join(out)


def build_report(out, scenario='default', controllers=ALL, preset='hydraulic', seed=None,
                 quiet=False):
    """Run the controllers, write the report into ``out``; return ``{name: scoring.Run}``."""
    from roofbolter_analysis import launcher
    from roofbolter_analysis import plots
    from roofbolter_analysis import scoring
    from roofbolter_plant.scenario import Scenario

    scen = Scenario.load(scenario)
    os.makedirs(out, exist_ok=True)
    runs = {}
    for i, name in enumerate(controllers):
        if not quiet:
            print('[%d/%d] %s ...' % (i + 1, len(controllers), name), flush=True)
        result = launcher.run(controller=name, scenario=scenario, preset=preset, seed=seed,
                              out=os.path.join(out, 'runs', name), quiet=True, plots=False)
        if not result['completed']:
            raise launcher.LaunchError('%s did not complete: see %s'
                                       % (name, result['run_dir']))
        runs[name] = result['scores']
        if not quiet:
            r = result['scores'].indices
            print('        MAAE %.4f  MEAE %.4f  MEACI %.4f  (%.1f s)'
                  % (r['MAAE'], r['MEAE'], r['MEACI'], result['elapsed']), flush=True)
    groups = [('Section 4.1: effectiveness of the proposed strategies (Tables 2-3)',
               [runs[n] for n in SECTION_41 if n in runs]),
              ('Section 4.2: effectiveness of SMC-INESO (Tables 4-5)',
               [runs[n] for n in SECTION_42 if n in runs])]
    tables = {'markdown': [], 'csv': [], 'json': []}
    for title, group in groups:
        if not group:
            continue
        for fmt in tables:
            tables[fmt].append((title, scoring.format_table(group, fmt=fmt)))
    with open(os.path.join(out, 'tables.md'), 'w') as f:
        f.write('# Performance indices (scenario %r, preset %r)\n\n' % (scen.name, preset))
        f.write('e = x_d1 - x2 (rad/s, x2 the true speed), u the control input before '
                'dead-zone compensation (A); best value of each column in bold.\n\n')
        for title, text in tables['markdown']:
            f.write('## %s\n\n%s\n' % (title, text))
    with open(os.path.join(out, 'tables.csv'), 'w') as f:
        for title, text in tables['csv']:
            f.write('# %s\n%s' % (title, text))
    with open(os.path.join(out, 'tables.json'), 'w') as f:
        json.dump({title: json.loads(text) for title, text in tables['json']}, f, indent=2)
    figdir = os.path.join(out, 'figures')
    plots.write_figures([runs[n] for n in SECTION_41 if n in runs], figdir, prefix='sec41_')
    plots.write_figures([runs[n] for n in SECTION_42 if n in runs], figdir, prefix='sec42_')
    plots.write_figures([runs[n] for n in OBSERVERS if n in runs], figdir, prefix='observers_')
    write_parameters(os.path.join(out, 'parameters.yaml'), scen, scen.params, controllers,
                     preset)
    with open(os.path.join(out, 'summary.md'), 'w') as f:
        f.write(summarize(groups, scen.params.f_nominal))
    return runs


def main(argv=None):
    ap = argparse.ArgumentParser(prog='compare', description=__doc__.splitlines()[0])
    ap.add_argument('--scenario', default='default')
    ap.add_argument('--out', help='report directory (default reports/<time>)')
    ap.add_argument('--controllers', default=','.join(ALL),
                    help='comma-separated controller names (default: all nine)')
    ap.add_argument('--preset', default='hydraulic', choices=('hydraulic', 'paper'))
    ap.add_argument('--seed', type=int)
    args = ap.parse_args(argv)
    from roofbolter_analysis.launcher import LaunchError
    from roofbolter_control.controllers import CONTROLLERS
    from roofbolter_plant.errors import ScenarioError
    names = [n.strip() for n in args.controllers.split(',') if n.strip()]
    unknown = [n for n in names if n not in CONTROLLERS]
    if unknown:
        ap.error('unknown controller(s) %s; valid: %s'
                 % (', '.join(unknown), ', '.join(CONTROLLERS)))
    out = args.out or os.path.join('reports', time.strftime('%Y%m%d-%H%M%S'))
    try:
        build_report(out, args.scenario, names, args.preset, args.seed)
    except ScenarioError as exc:
        print('compare: error: %s' % exc, file=sys.stderr)
        return 2
    except LaunchError as exc:
        print('compare: error: %s' % exc, file=sys.stderr)
        return 1
    with open(os.path.join(out, 'summary.md')) as f:
        print(f.read())
    with open(os.path.join(out, 'tables.md')) as f:
        print(f.read())
    print('report: %s' % os.path.abspath(out))
    return 0


if __name__ == '__main__':
    sys.exit(main())
