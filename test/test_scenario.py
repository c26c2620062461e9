"""Scenario files: the paper's load as the paper describes them; bad ones are refused with a
message naming the file, the field and what is accepted."""
import math

import pytest
import yaml

from admire_sim_ros.scenario import ScenarioError, load_scenario


def test_paper_scenarios(config_dir):
    s1 = load_scenario(config_dir / 'scenarios' / 'scenario1.yaml')
    assert s1.duration == 20.0 and s1.n_steps == 2000 and s1.period == 0.01
    assert s1.step_time == 1.0 and s1.failure_time == 10.0
    assert sorted(f.actuator_name for f in s1.faults) == ['LIE', 'LOE', 'RIE', 'ROE']
    assert all(f.type == 'outage' and f.duration == math.inf for f in s1.faults)
    ref = s1.reference([0.5, 1.0, 19.0])
    assert ref[0].tolist() == [0, 0]
    assert ref[2] == pytest.approx([math.radians(5), math.radians(1)])
    assert s1.actuators.limit == pytest.approx(math.radians(25)) and s1.uncertainty is None
    s2 = load_scenario(config_dir / 'scenarios' / 'scenario2.yaml')
    assert [r.name for r in s2.realisations][:2] == ['F=I', 'F=-I'] and len(s2.realisations) == 6
    assert [r.time_varying for r in s2.realisations] == [False] * 4 + [True] * 2
    F = s2.realisations[4].sequence((2, 2), 2000, 0.01)
    assert F.shape == (2000, 2, 2)
    import numpy as np
    assert np.allclose(np.linalg.norm(F, ord=2, axis=(1, 2)), 1.0)
    assert not np.allclose(F[0], F[-1])                         # time-varying


BASE = {'name': 't', 'duration': 5.0, 'references': [{'output': 'alpha', 'start': 1.0,
                                                       'value_deg': 2.0}]}


def _load(tmp_path, **changes):
    data = dict(BASE)
    data.update(changes)
    p = tmp_path / 'scenario.yaml'
    p.write_text(yaml.safe_dump(data))
    return p


@pytest.mark.parametrize('changes, field, message', [
    ({'faults': [{'actuators': 'rudder', 'type': 'outage', 'start': 1.0}]},
     r'faults\[0\].actuators', "unknown actuator 'rudder'; accepted: rc, lc, roe, rie, lie, loe"),
    ({'faults': [{'actuators': 'rc', 'type': 'melt', 'start': 1.0}]},
     r'faults\[0\].type', "unknown fault type 'melt'; accepted: outage, loss_of_effectiveness"),
    ({'faults': [{'actuators': 'rc', 'type': 'loss_of_effectiveness', 'start': 1.0, 'value': 1.5}]},
     r'faults\[0\].value', r'remaining effectiveness, in \[0, 1\)'),
    ({'faults': [{'actuators': 'rc', 'type': 'hardover', 'start': 1.0, 'value_deg': 40}]},
     r'faults\[0\].value', 'hardover value must be a deflection within'),
    ({'faults': [{'actuators': 'rc', 'type': 'outage', 'start': 9.0}]},
     r'faults\[0\].start', r'after the end of the run \(5.0 s\)'),
    ({'faults': [{'actuators': 'rc', 'type': 'outage', 'start': 1.0},
                 {'actuators': 'canards', 'type': 'stuck', 'start': 2.0}]},
     'faults', 'conflicting faults on RC'),
    ({'faults': [{'actuators': 'rc', 'type': 'outage', 'start': 1e308}]},
     r'faults\[0\].start', r'beyond the schedule: a start time must be within \[0, 1e\+06\] s'),
    ({'faults': [{'actuators': 'rc', 'type': 'outage', 'start': 1.0, 'duration': 1.7e308}]},
     r'faults\[0\].duration', r'outside \[1e-06, 1e\+06\] s'),
    ({'faults': [{'actuators': 'rc', 'type': 'outage', 'start': 1.0, 'duration': 0}]},
     r'faults\[0\].duration', 'a permanent fault has duration inf'),
    ({'faults': [{'actuators': 'rc', 'type': 'outage'}]},
     r'faults\[0\]', r"missing field\(s\) \['start'\]"),
    ({'references': [{'output': 'gamma', 'start': 1.0, 'value': 0.1}]},
     r'references\[0\].output', "unknown output 'gamma'; accepted: alpha, beta"),
    ({'references': [{'output': 'alpha', 'start': 7.0, 'value': 0.1}]},
     r'references\[0\].start', r'in \[0, 5.0\]'),
    ({'references': [{'output': 'alpha', 'start': 1.0, 'value': float('nan')}]},
     r'references\[0\].value', 'must be a finite number'),
    ({'duration': -1}, 'duration', 'must be a finite number'),
    ({'actuators': {'limit_deg': 25, 'limit': 0.4}}, 'actuators', 'not both'),
    ({'sensors': {'delay_steps': 2.5}}, 'sensors', 'delay_steps must be an integer'),
    ({'uncertainty': {'D': [[1]], 'E1': [[1]], 'E2': [[1]], 'realisations': ['sometimes']}},
     r'uncertainty.realisations\[0\]', "'sometimes' not understood"),
    ({'colour': 'red'}, 'scenario', r"unknown field\(s\) \['colour'\]"),
])
def test_bad_scenarios_are_refused_naming_file_and_field(tmp_path, changes, field, message):
    path = _load(tmp_path, **changes)
    with pytest.raises(ScenarioError, match=f'{path}: {field}: .*{message}'):
        load_scenario(path)


def test_missing_and_malformed_files(tmp_path):
    with pytest.raises(ScenarioError, match='not found'):
        load_scenario(tmp_path / 'nope.yaml')
    bad = tmp_path / 'bad.yaml'
    bad.write_text('name: [unclosed')
    with pytest.raises(ScenarioError, match='not valid YAML'):
        load_scenario(bad)


def test_timing_beyond_rk4s_stability_is_refused(tmp_path):
    """control_rate 3 Hz with 2 substeps is a 167 ms RK4 step, 3.3 x the 0.05 s actuator lag's
    rate: refused at load with the limit named; 3 Hz with 4 substeps (83 ms) flies."""
    from admire_sim_ros.scenario import parse_scenario
    base = {'name': 'x', 'duration': 3.0, 'references': [], 'control_rate': 3}
    with pytest.raises(ScenarioError, match=r'integration_substeps.*166.7 ms.*at most 2.5 x the lag '
                                    r'\(125.0 ms\)'):
        parse_scenario(dict(base, integration_substeps=2), 'p')
    assert parse_scenario(dict(base, integration_substeps=4), 'p').integration_substeps == 4


def test_a_step_beyond_the_plants_fastest_mode_is_refused(admire):
    import numpy as np

    from admire_sim_ros.aircraft.linear_model import LinearAircraft, rk4_step_problem
    plant = LinearAircraft(admire)
    fastest = max(abs(np.linalg.eigvals(admire.A)))
    assert rk4_step_problem(2.4 / fastest, plant) is None
    assert 'fastest mode' in rk4_step_problem(2.6 / fastest, plant)


def test_the_reference_at_one_time_is_the_arrays(config_dir):
    """Scenario.reference([t]) for one float (the controller's call each period, summed
    without arrays) equals the array path, bit for bit, at the steps' edges too."""
    import numpy as np
    for name in ('scenario1.yaml', 'scenario2.yaml'):
        s = load_scenario(config_dir / 'scenarios' / name)
        edges = [st.start + d for st in s.references for d in (-2e-9, -1e-9, 0.0, 1e-9)]
        times = np.concatenate((np.arange(0.0, 20.0, 0.01), edges)).tolist()
        batch = s.reference(np.array(times))
        for i, t in enumerate(times):
            one = s.reference([t])
            assert one.shape == (1, batch.shape[1]) and one.dtype == batch.dtype
            assert one.tobytes() == batch[i:i + 1].tobytes(), t
