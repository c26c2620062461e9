"""The samples of a campaign: each a scenario drawn from the campaign file's value specs.

Sample i is drawn from numpy's generator seeded [seed, i] alone, so it does not depend on the
others, on the chunking or on the workers. Its faults fall in sequence on disjoint admissible
actuator sets (`actuator_sets`, and the file's extra sets); the 6-DOF's axes (turbulence, gusts,
sensor errors) are drawn after the others, so a campaign without them draws as if they were not
there.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from admire_sim_ros.scenario import parse_scenario
from pftc_ros.campaign.spec import Campaign, base_scenario
from pftc_ros.synthesis.faults import enumerate_outages


@dataclass(frozen=True)
class Draw:
    """One sampled scenario: the scenario mapping (a scenario file's content) and labels."""

    index: int
    plant: str
    scenario: dict
    uncertainty: str
    F_label: str
    fault_class: str
    manoeuvre: str
    turbulence: str = 'none'          # Dryden intensity
    turbulence_seed: int = -1         # its noise streams' seed (-1: still air)
    gust: str = 'none'                # the 1-cosine gust, described
    gust_amplitude: float = 0.0       # m/s
    noise_scale: float = 0.0          # x the campaign's noise_std per channel
    bias_scale: float = 0.0           # x the campaign's bias per channel
    delay_steps: int = 0              # sample periods


def actuator_sets(model, max_failed: int) -> list:
    """The admissible sets of up to max_failed actuators (faults.enumerate_outages), as names."""
    return [list(c.failed) for c in enumerate_outages(model, max_failed).cases if c.failed]


def draw_sample(c: Campaign, i: int, sets: list) -> Draw:
    """Sample i of the campaign, from the generator seeded [seed, i] alone: the plant, the
    manoeuvre, the faults, the uncertainty, then the 6-DOF's axes, in this order."""
    rng = np.random.default_rng([c.seed, i])
    plant = c.plant.draw(rng)
    kind, refs = _manoeuvre(c.manoeuvre, rng, c.run['duration'])
    faults, fault_class = _faults(c.faults, rng, sets)
    scenario = base_scenario(c)
    scenario.update(name=f'{c.name}_{i}', references=refs, faults=faults)
    ukind, label, real = _uncertainty(c.uncertainty, rng)
    if real is not None:
        scenario['uncertainty'] = dict(c.uncertainty['matrices'], realisations=[real])
    # the 6-DOF's axes, drawn after the others (a campaign without them draws as if they were
    # not there)
    labels = {}
    for section, draw in (('turbulence', _turbulence), ('sensors', _sensors)):
        spec = getattr(c, section)
        if spec is not None:
            drawn, more = draw(spec, rng)
            if drawn is not None:
                scenario[section] = drawn
            labels.update(more)
    return Draw(i, plant, scenario, ukind, label, fault_class, kind, **labels)


def _manoeuvre(ms: dict, rng, duration: float) -> tuple:
    """(kind, references): alpha and beta steps or doublets (+A, -2A, +A at start, start + w,
    start + 2w), or the pilot scenario's references."""
    kind, start = ms['kind'].draw(rng), ms['start'].draw(rng)
    width = ms['width'].draw(rng)
    refs = []
    for out in ('alpha', 'beta'):
        amp = ms[f'{out}_deg'].draw(rng) * (1 if ms['sign'].draw(rng) == 'positive' else -1)
        if amp == 0 or kind == 'pilot':
            continue
        refs.append({'output': out, 'start': start, 'value_deg': amp})
        if kind == 'doublet':
            for dt, scale in ((width, -2), (2 * width, 1)):
                if start + dt <= duration:
                    refs.append({'output': out, 'start': start + dt, 'value_deg': scale * amp})
    if kind == 'pilot':
        refs = [dict(r) for r in ms['pilot_refs']]
    return kind, refs


def _faults(fs: dict, rng, sets: list) -> tuple:
    """(fault specs, fault class): faults in sequence, on disjoint admissible actuator sets
    (an extra set with probability extra_weight); the class is the one fault's type, 'none'
    or 'sequence'."""
    n = fs['count'].draw(rng)
    onsets = sorted(fs['onset'].draw(rng) for _ in range(n))
    if n and rng.random() < fs['at_start']:
        onsets[0] = 0.0
    faults, used, types = [], set(), []
    extra = [list(s) for s in fs['extra_sets']]
    for t0 in onsets:
        pool = extra if extra and rng.random() < fs['extra_weight'] else sets
        free = [s for s in pool if not used & set(s)] or \
            [s for s in sets + extra if not used & set(s)]
        if not free:
            break
        acts = free[int(rng.integers(len(free)))]
        ftype = fs['type'].draw(rng)
        spec = {'actuators': acts, 'type': ftype, 'start': t0}
        if ftype == 'loss_of_effectiveness':
            spec['value'] = fs['effectiveness'].draw(rng)
        elif ftype == 'hardover':
            spec['value_deg'] = fs['hardover_deg'].draw(rng)
        if rng.random() < fs['intermittent']:
            spec['duration'] = fs['duration'].draw(rng)
        used |= set(acts)
        faults.append(spec)
        types.append(ftype + (' (intermittent)' if 'duration' in spec else ''))
    fault_class = 'none' if not types else types[0] if len(types) == 1 else 'sequence'
    return faults, fault_class


def _uncertainty(us: dict, rng) -> tuple:
    """(kind, label, realisation or None): none, a constant F from the pool (I, -I, then
    random ones by seed), or a time-varying F redrawn every hold."""
    ukind = us['kind'].draw(rng)
    if ukind == 'none':
        return ukind, '', None
    if ukind == 'constant':
        j = int(rng.integers(us['pool']))
        real = 'identity' if j == 0 else 'minus_identity' if j == 1 else \
            {'random_constant': {'seed': j}}
        label = 'F=I' if j == 0 else 'F=-I' if j == 1 else f'constant F (seed {j})'
        return ukind, label, real
    seed, hold = int(rng.integers(2**31)), us['hold'].draw(rng)
    return ukind, f'random F (seed {seed}, hold {hold:.3g} s)', \
        {'random': {'seed': seed, 'hold': hold}}


def _turbulence(tu: dict, rng) -> tuple:
    """(the scenario's turbulence section or None, Draw labels): the Dryden intensity with its
    own seed and, with probability gusts.probability, one 1-cosine gust."""
    level = tu['intensity'].draw(rng)
    tseed = int(rng.integers(2**31))
    section, labels = {'intensity': level, 'seed': tseed}, {}
    gs = tu['gusts']
    if gs is not None and rng.random() < gs['probability']:
        gust = {'start_s': gs['start'].draw(rng), 'length_m': gs['length_m'].draw(rng),
                'amplitude_mps': gs['amplitude_mps'].draw(rng), 'axis': gs['axis'].draw(rng)}
        section['gusts'] = [gust]
        labels.update(gust=f'{gust["axis"]} {gust["amplitude_mps"]:.2f} m/s over '
                           f'{gust["length_m"]:.0f} m at {gust["start_s"]:.2f} s',
                      gust_amplitude=float(gust['amplitude_mps']))
    if level == 'none' and 'gusts' not in section:
        return None, labels
    labels.update(turbulence=level, turbulence_seed=tseed)
    return section, labels


def _sensors(se: dict, rng) -> tuple:
    """(the scenario's sensors section or None, Draw labels): the campaign's noise and bias
    per channel, each scaled by its drawn scale, and the delay in samples."""
    ns, bs = se['noise_scale'].draw(rng), se['bias_scale'].draw(rng)
    delay, sseed = se['delay_steps'].draw(rng), int(rng.integers(2**31))
    noise = [ns * v for v in se['noise_std']]
    bias = [bs * v for v in se['bias']]
    if not (any(noise) or any(bias) or delay):
        return None, {}
    return ({'noise_std': noise, 'bias': bias, 'delay_steps': int(delay), 'seed': sseed},
            {'noise_scale': float(ns) if any(noise) else 0.0,
             'bias_scale': float(bs) if any(bias) else 0.0, 'delay_steps': int(delay)})


def parse_draw(c: Campaign, d: Draw):
    """The Scenario of a drawn sample (admire_sim_ros.scenario.parse_scenario), its errors
    naming the campaign file and the sample."""
    return parse_scenario(d.scenario, f'{c.path}: sample {d.index}')
