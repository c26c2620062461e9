"""The report of a fault campaign (pftc_ros.campaign.execute): summary.md, figures and replay
files.

Degrees in the tables and plots (labelled); the Parquet rows keep SI units and radians.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from admire_sim_ros.aircraft.linear_model import INPUT_NAMES, load_linear_model
from pftc_ros.campaign.chunks import read_results
from pftc_ros.campaign.execute import make_context, replay
from pftc_ros.campaign.sampling import draw_sample
from pftc_ros.reports.figures import pyplot

OUTCOMES = ('survived', 'returned late', 'not returned', 'lost')


def outcomes(df):
    """Each run's outcome, one of OUTCOMES: lost (left the model's domain), not returned (in
    the domain, some fault window never back in the band), returned late (back, but later than
    the campaign's return_within), survived."""
    import pandas as pd
    out = pd.Series('survived', index=df.index)
    out[~df.survived] = 'returned late'
    out[~df.returned] = 'not returned'
    out[~df.in_domain] = 'lost'
    return out


def _pct(s) -> str:
    return f'{100 * s.mean():.1f} % ({int(s.sum())} of {len(s)})' if len(s) else '-'


def _num(v, fmt='.3f') -> str:
    """A number for a table: '-' where there is none (NaN, None)."""
    return '-' if v is None or not np.isfinite(v) else format(v, fmt)


def _matrix(df, col, order=None, value='survived') -> list:
    """Markdown rows: the share of runs with `value` (survived) per controller x values of
    `col`, and over all."""
    values = order or sorted(df[col].unique())
    lines = ['| controller | ' + ' | '.join(map(str, values)) + ' | all |',
             '|---|' + '---|' * (len(values) + 1)]
    for ctl, g in df.groupby('controller', sort=False):
        cells = [_pct(g.loc[g[col] == v, value]) for v in values]
        lines.append(f'| {ctl} | ' + ' | '.join(cells) + f' | {_pct(g[value])} |')
    return lines


def _stats(x) -> str:
    """median / 95th percentile / largest of the finite values, and how many there are."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if not x.size:
        return '-'
    return f'{np.median(x):.3g} / {np.percentile(x, 95):.3g} / {x.max():.3g} ({x.size})'


def _scenario_file(out_dir: Path, draw) -> Path:
    path = out_dir / 'replay' / f'sample_{draw.index}.yaml'
    path.parent.mkdir(parents=True, exist_ok=True)
    head = (f'# Sample {draw.index} of the campaign (pftc-campaign); the node graph (launch.sh) '
            f'flies it without the uncertainty F.\n')
    path.write_text(head + yaml.safe_dump(draw.scenario, sort_keys=False))
    return path


def commands(c, out_dir: Path, controller: str, sample: int, plant: str, gains: str) -> tuple:
    """The two commands replaying one run: the batch simulator, and the node graph."""
    batch = (f'pftc-campaign {c.path} --replay {controller}:{sample} --output-dir '
             f'{out_dir.parent}')
    graph = (f'./launch.sh --scenario {out_dir / "replay" / f"sample_{sample}.yaml"} '
             f'--gains {gains}' + (' --plant sixdof' if plant == 'sixdof' else ''))
    return batch, graph


def replay_files(out_dir: Path, c, draw, claim, result, row) -> list:
    """A replayed run's scenario file and its time-history figure."""
    scen = _scenario_file(out_dir, draw)
    fig = out_dir / 'replay' / f'{claim.name}_{draw.index}.png'
    _history_figure([(claim.name, draw, result, row)], fig)
    return [scen, fig]


def _history_figure(items, path: Path):
    plt = pyplot()
    fig, axes = plt.subplots(len(items), 3, figsize=(13, 2.6 * len(items)), squeeze=False)
    for ax, (name, draw, res, row) in zip(axes, items):
        t = res.t
        for j, label in enumerate(('alpha', 'beta')):
            ax[j].plot(t, np.degrees(res.y_ref[:, j]), 'k--', lw=0.8, label='reference')
            ax[j].plot(t, np.degrees(res.y[:, j]), lw=1.0, label=label)
            ax[j].set_ylabel(f'{label} (deg)')
        ax[2].plot(t, np.degrees(res.delta), lw=0.8)
        ax[2].set_ylabel('surfaces (deg)')
        ax[2].legend(INPUT_NAMES, fontsize=6, ncol=3)
        for f in draw.scenario['faults']:
            for a in ax:
                a.axvline(f['start'], color='r', lw=0.6, alpha=0.6)
        status = 'lost' if not row['in_domain'] else ('survived' if row['survived'] else
                                                      'not returned')
        ax[0].set_title(f'{name} sample {draw.index}: {status}; {row["faults"]}'[:110],
                        fontsize=7, loc='left')
        for a in ax:
            a.set_xlabel('t (s)')
            a.grid(alpha=0.3)
    # fixed margins (in inches: the figure is 2.6 in per run) rather than tight_layout, which
    # measures every tick label of the 3 x runs panels again (5 s of the summary's 18 for 25 runs)
    height = fig.get_figheight()
    fig.subplots_adjust(left=0.05, right=0.99, wspace=0.25, bottom=0.5 / height,
                        top=1 - 0.25 / height, hspace=0.75)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _figures(df, fig_dir: Path) -> list:
    """The summary's figures: survival per controller and fault class (and against the
    turbulence intensity where it varies), the distributions of returning times and ratios."""
    fig_dir.mkdir(parents=True, exist_ok=True)
    ctls = list(dict.fromkeys(df['controller']))
    classes = sorted(df['fault_class'].unique())
    out = [_survival_figure(df, ctls, classes, fig_dir / 'survival_matrix.png')]
    if 'turbulence' in df.columns and df['turbulence'].nunique() > 1:
        out.append(_turbulence_figure(df, ctls, classes, fig_dir / 'survival_turbulence.png'))
    out.append(_distributions_figure(df, ctls, fig_dir / 'distributions.png'))
    return out


def _survival_figure(df, ctls, classes, path: Path) -> Path:
    """Survival (%) per controller and fault class as a coloured matrix, each cell labelled
    with survived/runs."""
    plt = pyplot()
    cells = [[df.loc[(df.controller == c) & (df.fault_class == k), 'survived'] for k in classes]
             for c in ctls]
    M = np.array([[g.mean() if len(g) else np.nan for g in row] for row in cells])
    fig, ax = plt.subplots(figsize=(1.6 + 1.3 * len(classes), 0.9 + 0.5 * len(ctls)))
    im = ax.imshow(100 * M, vmin=0, vmax=100, cmap='RdYlGn', aspect='auto')
    ax.set_xticks(range(len(classes)), classes, rotation=30, ha='right', fontsize=7)
    ax.set_yticks(range(len(ctls)), ctls, fontsize=7)
    for i in range(len(ctls)):
        for j in range(len(classes)):
            if np.isfinite(M[i, j]):
                g = cells[i][j]
                ax.text(j, i, f'{100 * M[i, j]:.0f} %\n{int(g.sum())}/{len(g)}', ha='center',
                        va='center', fontsize=6)
    fig.colorbar(im, label='survived (%)')
    ax.set_title('survival per controller and fault class (%, survived/runs)', fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _distributions_figure(df, ctls, path: Path) -> Path:
    """Per controller the returning times after the faults, and the peak ratios of the covered
    runs and of the others (log scale, the bound 1 marked)."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(12, 3.8))
    ratio_all = df['peak_ratio'].to_numpy(dtype=float)
    ratio_all = ratio_all[np.isfinite(ratio_all) & (ratio_all > 0)]
    bins = np.geomspace(max(ratio_all.min(), 1e-3), max(ratio_all.max(), 1.01), 60) \
        if ratio_all.size else 10
    for i, c in enumerate(ctls):
        g = df[df.controller == c]
        times = np.concatenate([np.asarray(r, dtype=float) for r in g['return_times']] or [[]])
        times = times[np.isfinite(times)]
        axes[0].hist(times, bins=50, histtype='step', label=c)
        colour = f'C{i}'
        for covered, style in ((False, '-'), (True, '--')):
            ratio = g.loc[g.covered == covered, 'peak_ratio'].to_numpy(dtype=float)
            ratio = ratio[np.isfinite(ratio)]
            if ratio.size:
                axes[1].hist(ratio, bins=bins, histtype='step', color=colour, ls=style,
                             label=f'{c}{" (covered)" if covered else ""}')
    axes[0].set_xlabel('returning time after a fault (s)')
    axes[0].set_ylabel('faults')
    axes[1].axvline(1.0, color='k', lw=0.8)
    axes[1].set_xscale('log')
    axes[1].set_xlabel('peak ||z_a|| / (gamma peak ||y_r||); dashed: covered runs, which must '
                       'stay <= 1', fontsize=8)
    axes[1].set_ylabel('runs')
    axes[0].legend(fontsize=7)
    axes[1].legend(fontsize=6, ncol=2)
    for a in axes:
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


TURBULENCE_ORDER = ('none', 'light', 'moderate', 'severe')


def _turbulence_figure(df, ctls, classes, path: Path) -> Path:
    """Survival (%) against the turbulence intensity, one panel per controller, a line per
    fault class, each point labelled with survived/runs."""
    plt = pyplot()
    levels = [k for k in TURBULENCE_ORDER if k in set(df.turbulence)] + sorted(
        set(df.turbulence) - set(TURBULENCE_ORDER))
    fig, axes = plt.subplots(1, len(ctls), figsize=(3.2 * len(ctls), 3.2), squeeze=False,
                             sharey=True)
    for ax, ctl in zip(axes[0], ctls):
        g = df[df.controller == ctl]
        for i, cls in enumerate(classes):
            pts = [g[(g.fault_class == cls) & (g.turbulence == lv)].survived for lv in levels]
            x = [j for j, p in enumerate(pts) if len(p)]
            y = [100 * pts[j].mean() for j in x]
            ax.plot(x, y, 'o-', ms=3, lw=1, color=f'C{i}', label=cls)
            for j, v in zip(x, y):
                ax.annotate(f'{int(pts[j].sum())}/{len(pts[j])}', (j, v), fontsize=5,
                            textcoords='offset points', xytext=(2, 2))
        ax.set_xticks(range(len(levels)), levels, fontsize=7)
        ax.set_title(ctl, fontsize=8)
        ax.set_xlabel('turbulence')
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel('survived (%)')
    axes[0][-1].legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def worst_cases(df) -> list:
    """Runs worth replaying, each (row, why): per controller its worst covered run (largest
    peak ratio: where the certificate is nearest to failing) and its worst survivor (the
    survived run with the largest peak alpha deviation); per fault class the in-domain run,
    over all controllers, with the largest peak alpha deviation (the hardest case still flown),
    and the latest-lost run (a loss after the fault, not a hardover lost at once)."""
    picks = []
    for ctl, g in df.groupby('controller', sort=False):
        cov = g[g.covered & np.isfinite(g.peak_ratio)]
        if len(cov):
            picks.append((cov.sort_values('peak_ratio').iloc[-1],
                          'worst covered run: largest peak ratio'))
        surv = g[g.survived]
        if len(surv):
            picks.append((surv.sort_values('peak_dev_alpha').iloc[-1],
                          'worst survivor: largest alpha deviation'))
    for cls, g in df.groupby('fault_class', sort=True):
        flown = g[g.in_domain]
        if len(flown):
            picks.append((flown.sort_values('peak_dev_alpha').iloc[-1],
                          f'{cls}: the largest alpha deviation flown'))
        lost = g[~g.in_domain]
        if len(lost):
            picks.append((lost.sort_values('lost_at').iloc[-1], f'{cls}: lost latest'))
    return picks


def _outcome_lines(df, c) -> list:
    lines = ['## Outcomes per controller', '',
             f'survived: in the domain and back within {c.return_within:g} s after each fault; '
             f'returned late: back, later than that; not returned: in the domain, some fault '
             f'never recovered from; lost: left the model\'s domain. Runs (% of the '
             f'controller\'s).', '',
             '| controller | ' + ' | '.join(OUTCOMES) + ' | runs |',
             '|---|' + '---|' * (len(OUTCOMES) + 1)]
    out = outcomes(df)
    for ctl, g in df.groupby('controller', sort=False):
        o = out[g.index]
        cells = [f'{int((o == k).sum())} ({100 * (o == k).mean():.1f} %)' for k in OUTCOMES]
        lines.append(f'| {ctl} | ' + ' | '.join(cells) + f' | {len(g)} |')
    return lines + ['']


#: the 6-DOF criteria's verdict columns (scoring.Scorer) and their names in the tables
CRITERIA = (('crit_alpha', 'alpha back'), ('crit_beta', 'beta back / bounded'),
            ('crit_phi', 'wings level'), ('crit_no_saturation', 'no working surface saturated'),
            ('crit_in_domain', 'in the domain'))


def _why(r) -> str:
    """Why a 6-DOF run fails its criteria, with the values (deg, s)."""
    from pftc_ros.synthesis.sixdof_loop import BETA_BOUND_DEG, PHI_LIMIT_DEG, RETURN_S
    parts = []
    if not r.crit_in_domain:
        parts.append(f'left the domain at {r.lost_at:.2f} s ({r.lost_reason})')
    if not r.crit_alpha:
        parts.append(f'alpha back after {_num(r.alpha_return_s, ".2f")} s (> {RETURN_S:g})'
                     if np.isfinite(r.alpha_return_s) else 'alpha not back')
    if not r.crit_beta:
        parts.append((f'beta back after {_num(r.beta_return_s, ".2f")} s (> {RETURN_S:g})'
                      if np.isfinite(r.beta_return_s) else 'beta not back') if r.beta_holdable
                     else f'max abs beta {np.degrees(r.peak_beta_after_fault):.2f} deg '
                          f'(> {BETA_BOUND_DEG:g}, not holdable)')
    if not r.crit_phi:
        parts.append(f'max abs phi {np.degrees(r.peak_phi):.1f} deg (> {PHI_LIMIT_DEG:g})')
    if not r.crit_no_saturation:
        parts.append('a working surface saturated')
    return '; '.join(parts)


def _sixdof_lines(df, c) -> list:
    """The 6-DOF sections: first where the linear certificate and the nonlinear flight disagree,
    then the criteria per controller and the certificate marks."""
    six = df[df.plant == 'sixdof']
    if six.empty or 'criteria_met' not in six.columns:
        return []
    return (_disagreement_lines(six, c) + _criteria_lines(six) + _criteria_matrices(six)
            + [''])


def _disagreement_lines(six, c) -> list:
    """The 6-DOF runs whose fault case the linear certificate covers that fail the 6-DOF
    criteria (fewest other axes first), and per controller how many of the covered ones fail."""
    dis = six[six.disagreement]
    lines = ['## Where the linear certificate and the nonlinear flight disagree', '',
             'Runs whose fault case the design\'s linear certificate covers (`linear_certificate` '
             'covered: effectiveness faults in the hull of its vertices, constant from the '
             'start for Theorem 1/2 or switching for a common Lyapunov matrix, F within its '
             'bound; judged on the fault case alone) that fail the 6-DOF criteria on the 6-DOF. '
             'The certificate speaks for the linear model only: the 6-DOF itself, turbulence, '
             'gusts and sensor errors are axes it has nothing to say for (`uncertified_axes`).',
             '']
    if len(dis):
        lines += [f'{len(dis)} such runs; the first {min(len(dis), 40)} (fewest other axes '
                  f'first), with why:', '',
                  '| controller | sample | faults | manoeuvre | turbulence | gust | sensors | '
                  'why (deg, s) | replay |', '|---|---|---|---|---|---|---|---|---|']
        order = dis.assign(_n=dis.uncertified_axes.str.count(';')).sort_values(
            ['_n', 'controller', 'sample'])
        for _, r in order.head(40).iterrows():
            sens = ('-' if not (r.noise_scale or r.bias_scale or r.delay_steps) else
                    f'noise x{r.noise_scale:g}, bias x{r.bias_scale:g}, delay {r.delay_steps}')
            lines.append(f'| {r.controller} | {r["sample"]} | {r.faults} | {r.manoeuvre} | '
                         f'{r.turbulence} | {r.gust} | {sens} | {_why(r)} | '
                         f'`pftc-campaign {c.path} --replay {r.controller}:{r["sample"]}` |')
    else:
        lines.append('None: every covered fault case flown on the 6-DOF met the 6-DOF criteria.')
    lines += ['', 'Per controller:', '']
    covered = six[six.linear_certificate == 'covered']
    lines += ['| controller | covered fault cases flown | failed the criteria | of those with '
              'no turbulence, gust or sensor error |', '|---|---|---|---|']
    for ctl, g in covered.groupby('controller', sort=False):
        bad = g[~g.criteria_met]
        bare = g[g.uncertified_axes == '6-DOF']
        lines.append(f'| {ctl} | {len(g)} | {len(bad)} ({100 * len(bad) / len(g):.1f} %) | '
                     f'{int((~bare.criteria_met).sum())} of {len(bare)} |')
    return lines


def _criteria_lines(six) -> list:
    """Per controller the share of 6-DOF runs meeting each criterion, and what the linear
    certificate says of the fault cases flown."""
    lines = ['', '## The 6-DOF criteria per controller', '',
             'sixdof_loop.criteria after every fault: alpha back in its 5 % band within 3 s, '
             'beta too where the surfaces left can hold the sideslip with level wings '
             '(otherwise |beta| <= 1.5 deg), |phi| <= 10 deg while |theta| < 80 deg, no '
             'working surface saturated, in the domain. Runs meeting each (%).', '',
             '| controller | design | ' + ' | '.join(n for _, n in CRITERIA) +
             ' | all criteria | survived (campaign score) | runs |',
             '|---|---|' + '---|' * (len(CRITERIA) + 3)]
    for ctl, g in six.groupby('controller', sort=False):
        cells = [f'{100 * g[k].mean():.1f} %' for k, _ in CRITERIA]
        lines.append(f'| {ctl} | {g.design.iloc[0]} | ' + ' | '.join(cells) +
                     f' | {_pct(g.criteria_met)} | {_pct(g.survived)} | {len(g)} |')
    lines += ['', 'What the linear certificate says of the fault cases flown (runs; criteria met):',
              '', '| controller | covered | not covered | no certificate |', '|---|---|---|---|']
    for ctl, g in six.groupby('controller', sort=False):
        cells = []
        for k in ('covered', 'not covered', 'no certificate'):
            h = g[g.linear_certificate == k]
            cells.append(f'{len(h)}; {_pct(h.criteria_met)}' if len(h) else '-')
        lines.append(f'| {ctl} | ' + ' | '.join(cells) + ' |')
    return lines


def _criteria_matrices(six) -> list:
    """The 6-DOF criteria met per controller against the turbulence intensity, the manoeuvre,
    the fault class, the sensors, a discrete gust and the sensor delay."""
    lines = ['', '## The 6-DOF criteria per controller and turbulence intensity', '']
    lines += _matrix(six, 'turbulence', [k for k in TURBULENCE_ORDER if k in set(six.turbulence)],
                     value='criteria_met')
    for col, title in (('manoeuvre', 'manoeuvre'), ('fault_class', 'fault class')):
        lines += ['', f'## The 6-DOF criteria per controller and {title}', '']
        lines += _matrix(six, col, value='criteria_met')
    sens = six.assign(sensors=np.where((six.noise_scale > 0) | (six.bias_scale != 0) |
                                       (six.delay_steps > 0), 'with errors', 'ideal'),
                      gusted=np.where(six.gust != 'none', 'a gust', 'no gust'))
    for col, title in (('sensors', 'sensors'), ('gusted', 'discrete gust'),
                       ('delay_steps', 'sensor delay (samples)')):
        lines += ['', f'## The 6-DOF criteria per controller and {title}', '']
        lines += _matrix(sens, col, value='criteria_met')
    return lines


def write_report(c, out_dir: Path, stats: dict) -> Path:
    """summary.md, figures and the worst cases' replay files; returns the summary path."""
    df = read_results(out_dir)
    ctx = make_context(c, load_linear_model(c.model_path))
    claims = {cl.name: cl for cl in ctx.claims}
    lines = _head_lines(c, df, stats, len(claims))
    path = out_dir / 'summary.md'
    if df.empty:
        path.write_text('\n'.join(lines + ['', 'No results yet.']) + '\n')
        return path
    lines += _scoring_lines(df, c) + _sixdof_lines(df, c) + _outcome_lines(df, c)
    lines += _survival_lines(df) + _peak_lines(df)
    lines += _certificate_lines(df, claims) + _defect_lines(df, c)
    worst, items = _worst_lines(c, out_dir, df, ctx, claims)
    lines += worst
    figs = _figures(df, out_dir / 'figures')
    if items:
        _history_figure(items, out_dir / 'figures' / 'worst_cases.png')
        figs.append(out_dir / 'figures' / 'worst_cases.png')
    lines += ['', '## Figures', ''] + [f'![{p.stem}](figures/{p.name})' for p in figs]
    path.write_text('\n'.join(lines) + '\n')
    return path


def _head_lines(c, df, stats: dict, n_controllers: int) -> list:
    """The title, the description, the campaign's size and this invocation's speed."""
    lines = [f'# Campaign {c.name}', '', c.description, '',
             f'Campaign file `{c.path}`, seed {c.seed}: {c.samples} samples x '
             f'{n_controllers} controllers = {stats["runs"]} runs in {stats["tasks"]} chunks of '
             f'up to {c.chunk_size}; {len(df)} rows on disk.']
    if stats.get('ran'):
        lines.append(f'This invocation ran {stats["ran"]} runs in {stats["wall_s"]:.1f} s '
                     f'({stats["ran"] / stats["wall_s"] * 60:,.0f} runs per minute, Dask '
                     f'scheduling and Parquet included).')
    return lines


def _scoring_lines(df, c) -> list:
    """The integration paths the runs took, and what surviving means."""
    paths = df.groupby('method').size().to_dict()
    return [f'Integration paths: {", ".join(f"{k} {v}" for k, v in paths.items())} runs '
            f'(exact: the discrete-time ZOH path; rk4: the 6-DOF and time-varying F).', '',
            f'A run **survives** when it stays in the model\'s domain and, after each fault, '
            f'both outputs are back for good within {c.return_within:g} s in the '
            f'{100 * c.band:g} % band (|y - r| within {100 * c.band:g} % of the manoeuvre\'s '
            f'largest amplitude) before the next fault. Lost = left the domain.', '']


def _survival_lines(df) -> list:
    """Survival per controller against the fault class, the plant, the uncertainty, the
    manoeuvre and the turbulence intensity."""
    lines = ['## Survival per controller and fault class', '']
    lines += _matrix(df, 'fault_class')
    for col, title in (('plant', 'plant'), ('uncertainty', 'uncertainty'),
                       ('manoeuvre', 'manoeuvre'), ('turbulence', 'turbulence intensity')):
        if col in df.columns and df[col].nunique() >= 1:
            lines += ['', f'## Survival per controller and {title}', '']
            lines += _matrix(df, col)
    return lines


def _peak_lines(df) -> list:
    """Per controller the runs lost and not returned, and the returning times, peak deviations
    and deflections of the runs in the domain."""
    lines = ['', '## Returning times and peaks', '',
             'Over the runs that stayed in the domain (lost runs are counted, not pooled: '
             'their histories stop at the loss): median / 95th percentile / largest (runs); '
             'deviations and deflections in deg.', '',
             '| controller | lost | not returned | returning time (s) | peak alpha dev | '
             'peak beta dev | largest surface | saturated runs |', '|---|---|---|---|---|---|---|---|']
    for ctl, g_all in df.groupby('controller', sort=False):
        g = g_all[g_all.in_domain]
        times = np.concatenate([np.asarray(r, dtype=float) for r in g['return_times']] or [[]])
        surf = np.degrees(g[[f'peak_{a}' for a in INPUT_NAMES]].max(axis=1))
        lines.append(f'| {ctl} | {(~g_all.in_domain).sum()} | {(~g.returned).sum()} | '
                     f'{_stats(times)} | {_stats(np.degrees(g.peak_dev_alpha))} | '
                     f'{_stats(np.degrees(g.peak_dev_beta))} | {_stats(surf)} | '
                     f'{g.saturated.sum()} |')
    return lines


def _certificate_lines(df, claims: dict) -> list:
    """What covered means, and per controller its certificate, its covered runs, the largest
    ratio among them, its defects and the ratios of the runs not covered."""
    lines = ['', '## Against the certificate', '',
             'Covered: the run is one the design\'s certificate speaks for (see '
             '`pftc_ros/campaign/coverage.py`): the linear plant, effectiveness faults in the '
             'convex hull of the design\'s vertices, constant from the start for Theorem 1/2 '
             '(parameter-dependent Lyapunov function) or switching at will for the classical '
             'peak-to-peak design (common Lyapunov matrix), F = 0 (||F|| <= 1, also '
             'time-varying, for Theorem 2), no saturation. The ratio is peak ||z_a|| / '
             '(gamma peak ||y_r||): above 1 on a covered run is a **defect**. The simulation '
             'has what the design leaves out (100 Hz sampling, the 0.05 s actuator lag), so a '
             'defect may come from those.', '',
             '| controller | method | gamma | Lyapunov | covered | largest ratio (covered) | '
             'defects | ratio, not covered and in the domain (median / 95 % / max) | lost, '
             'not covered |',
             '|---|---|---|---|---|---|---|---|---|']
    for ctl, g in df.groupby('controller', sort=False):
        cl = claims.get(ctl)
        cov = g[g.covered]
        free = g[~g.covered]
        lines.append(f'| {ctl} | {cl.method if cl else "?"} | {g.gamma.iloc[0]:.4g} '
                     f'({cl.gamma_kind if cl else "?"}) | {cl.lyapunov if cl else "?"} | '
                     f'{len(cov)} | {_num(cov.peak_ratio.max()) if len(cov) else "-"} | '
                     f'{int(g.defect.sum())} | {_stats(free[free.in_domain].peak_ratio)} | '
                     f'{int((~free.in_domain).sum())} |')
    return lines


def _defect_lines(df, c) -> list:
    """The defects (covered runs above the bound or lost), worst first, and why the other runs
    are not covered."""
    defects = df[df.defect]
    lines = ['']
    if len(defects):
        lines += [f'**{len(defects)} defects** (covered runs above the bound or lost), the first '
                  f'{min(len(defects), 30)}:', '',
                  '| controller | sample | faults | ratio | in domain | replay |',
                  '|---|---|---|---|---|---|']
        for _, r in defects.sort_values('peak_ratio', ascending=False).head(30).iterrows():
            lines.append(f'| {r.controller} | {r["sample"]} | {r.faults} | {_num(r.peak_ratio, ".4f")} | '
                         f'{r.in_domain} | `pftc-campaign {c.path} --replay '
                         f'{r.controller}:{r["sample"]}` |')
    else:
        lines.append(f'No defect: every one of the {int(df.covered.sum())} covered runs stayed '
                     f'within gamma times the reference peak.')
    lines += ['', 'Why runs are not covered (runs, and their ratio median / 95 % / max):', '',
              '| controller | reason | runs | lost | ratio, in the domain |', '|---|---|---|---|---|']
    for (ctl, why), g in df[~df.covered].groupby(['controller', 'coverage'], sort=False):
        lines.append(f'| {ctl} | {why} | {len(g)} | {int((~g.in_domain).sum())} | '
                     f'{_stats(g[g.in_domain].peak_ratio)} |')
    return lines


def _worst_lines(c, out_dir: Path, df, ctx, claims: dict) -> tuple:
    """(lines, replayed): the worst cases (worst_cases), each with its two replay commands,
    its scenario file written and its run flown again; replayed: (controller, draw, result,
    row) of each replay that flew, for the worst cases' figure."""
    lines = ['', '## Worst cases', '',
             'Each replays with the batch simulator (`--replay`, writes its time history), and '
             'through the ROS 2 node graph with launch.sh (without F: the graph has none).', '']
    items = []
    for row, why in worst_cases(df):
        draw = draw_sample(c, int(row['sample']), ctx.sets)
        _scenario_file(out_dir, draw)
        lines += _worst_case_lines(c, out_dir, row, why, claims[row.controller])
        try:
            result, rrow, d, _ = replay(c, row.controller, int(row['sample']), ctx)
            items.append((row.controller, d, result, rrow))
        except Exception as exc:             # the report must not hide the rest
            lines.append(f'  - (replay failed: {exc})')
    return lines, items


def _worst_case_lines(c, out_dir: Path, row, why: str, claim) -> list:
    """One worst case: what it flew, how it ended, and the commands replaying it."""
    gains = claim.path if not Path(claim.path).is_relative_to(Path.cwd()) else \
        str(Path(claim.path).relative_to(Path.cwd()))
    batch, graph = commands(c, out_dir, row.controller, int(row['sample']), row.plant, gains)
    status = (f'lost at {row.lost_at:.2f} s ({row.lost_reason})' if not row.in_domain else
              f'max returning time {_num(row.max_return_time, ".2f")} s, peak alpha deviation '
              f'{np.degrees(row.peak_dev_alpha):.2f} deg, ratio {_num(row.peak_ratio)}')
    unc = row.F or row.uncertainty
    return [f'- **{row.controller}**, sample {row["sample"]} ({why}): {row.plant}, '
            f'{row.faults}; {unc}; {row.manoeuvre}; {status}',
            f'  - `{batch}`', f'  - `{graph}`']
