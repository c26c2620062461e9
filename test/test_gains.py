"""Gains files: the committed ones verify and are what the configs regenerate; a corrupted,
mismatched or uncertified file is refused; a failed design writes no file."""
import json

import numpy as np
import pytest

from admire_sim_ros.aircraft.linear_model import LinearModel
from pftc_ros.cli.design import main
from pftc_ros.synthesis.design import load_config, run_design
from pftc_ros.synthesis.gains import GainsFileError, load_gains, write_gains

COMMITTED = ('pftc_theorem1', 'pftc_theorem2', 'nominal_p2p', 'p2p_all_vertices', 'lq_hinf_pftc')


@pytest.mark.parametrize('name', COMMITTED)
def test_committed_gains_files_load_and_verify(config_dir, admire, name):
    g = load_gains(config_dir / 'gains' / f'{name}.json', admire)
    assert g.K.shape == (6, 7) and g.name == name
    assert g.payload['K_columns'] == ['int_e_alpha', 'int_e_beta', 'alpha', 'beta', 'p', 'q', 'r']
    assert g.payload['certificate']['passed'] is True
    assert g.K_e.shape == (6, 2) and g.K_x.shape == (6, 5)


def test_theorem1_gains_are_what_its_config_regenerates(config_dir, admire, tmp_path):
    committed = load_gains(config_dir / 'gains' / 'pftc_theorem1.json', admire)
    payload, path = run_design(load_config(config_dir / 'design' / 'theorem1.yaml'),
                               tmp_path / 't1.json')
    fresh = load_gains(path, admire)
    assert fresh.gamma == pytest.approx(committed.gamma, rel=1e-4)
    np.testing.assert_allclose(fresh.K, committed.K, atol=1e-3 * np.abs(committed.K).max())
    assert payload['solver']['clarabel_status'] == 'Solved'
    assert payload['model']['checksum'] == admire.checksum()
    assert payload['versions']['cvxpy'] and payload['design_time_s'] > 0


@pytest.fixture
def gains_payload(config_dir):
    return json.loads((config_dir / 'gains' / 'pftc_theorem1.json').read_text())


def test_edited_file_is_refused(tmp_path, admire, gains_payload):
    gains_payload['K'][0][0] *= 1.01
    p = tmp_path / 'edited.json'
    p.write_text(json.dumps(gains_payload))
    with pytest.raises(GainsFileError, match='payload checksum mismatch'):
        load_gains(p, admire)


def test_a_file_holding_nan_is_refused_by_name(tmp_path, admire, gains_payload):
    """NaN or Infinity (valid to Python's JSON reader, never written by pftc-design) is a
    GainsFileError that says so, not a traceback from the checksum."""
    gains_payload['gamma'] = float('nan')
    p = tmp_path / 'nan.json'
    p.write_text(json.dumps(gains_payload))
    with pytest.raises(GainsFileError, match='NaN or Infinity'):
        load_gains(p, admire)


def test_truncated_file_is_refused(tmp_path, admire, config_dir):
    p = tmp_path / 'cut.json'
    p.write_text((config_dir / 'gains' / 'pftc_theorem1.json').read_text()[:500])
    with pytest.raises(GainsFileError, match='not valid JSON'):
        load_gains(p, admire)


def test_other_model_is_refused(tmp_path, admire, config_dir):
    A = admire.A.copy()
    A[3, 0] *= 1.1
    other = LinearModel(A=A, B=admire.B, C=admire.C)
    with pytest.raises(GainsFileError, match='designed for model sha256:.*redesign'):
        load_gains(config_dir / 'gains' / 'pftc_theorem1.json', other)


def test_failed_certificate_is_refused_even_with_a_valid_checksum(tmp_path, admire, gains_payload):
    gains_payload['certificate']['passed'] = False
    gains_payload['certificate']['failures'] = ['vertex x: unstable']
    p = write_gains(tmp_path / 'uncertified.json', gains_payload)
    with pytest.raises(GainsFileError, match='certificate did not pass: vertex x: unstable'):
        load_gains(p, admire)


def _config(tmp_path, config_dir, **overrides):
    base = (config_dir / 'design' / 'base' / 'paper_common.yaml').resolve()
    lines = [f'extends: {base}', 'name: test_design', 'method: theorem1', 'uncertainty: null',
             f'output: {tmp_path / "out.json"}']
    lines += [f'{k}: {v}' for k, v in overrides.items()]
    p = tmp_path / 'design.yaml'
    p.write_text('\n'.join(lines) + '\n')
    return p


def test_cli_writes_a_gains_file_and_prints_the_certificate(tmp_path, config_dir, admire, capsys):
    cfg = _config(tmp_path, config_dir, **{'lambda': '{value: 1.4}'})
    assert main([str(cfg)]) == 0
    out = capsys.readouterr().out
    assert 'certificate: PASSED' in out and 'elevons_out' in out
    assert load_gains(tmp_path / 'out.json', admire).method == 'theorem1'


def test_cli_infeasible_design_writes_no_file(tmp_path, config_dir, capsys):
    cfg = _config(tmp_path, config_dir, **{'lambda': '{value: 50.0}'})
    assert main([str(cfg)]) == 1
    err = capsys.readouterr().err
    assert 'design failed, no gains file written' in err and 'Clarabel: ' in err
    assert not (tmp_path / 'out.json').exists()
    assert not list(tmp_path.glob('out.json.*'))   # no temporary file left behind


@pytest.mark.parametrize('overrides, message', [
    ({'method': 'theorem3'}, "method 'theorem3' unknown; accepted: theorem1, theorem2, p2p, lq_hinf"),
    ({'lambda': '{value: -1}'}, 'lambda.value must be a finite number > 0'),
    ({'lambda': '{search: [2.0, 1.0]}'}, r'lambda.search\[1\] must be a finite number > 2.0'),
    ({'margin': '2.0'}, r'margin must be a finite number in \(0, 1\)'),
    ({'performance_weights': '{integral_error: [0, 0], outputs: [1, 1], deflections: [1, 1]}'},
     'performance weight "deflections" needs 6 values'),
    ({'method': 'theorem2'}, 'theorem2 needs an "uncertainty" section'),
    ({'lambdaa': '{value: 1}'}, r"unknown field\(s\) \['lambdaa'\]"),
])
def test_cli_refuses_a_bad_config_naming_the_field(tmp_path, config_dir, capsys, overrides, message):
    cfg = _config(tmp_path, config_dir, **overrides)
    assert main([str(cfg)]) == 2
    err = capsys.readouterr().err
    assert 'config refused' in err and str(cfg) in err
    import re
    assert re.search(message, err), err
    assert not (tmp_path / 'out.json').exists()


@pytest.mark.parametrize('overrides, message', [
    ({'certificate': '{hull_samples: 1000000000}'},
     r'certificate.hull_samples must be an integer in \[1, 100,000\], got 1000000000 \(about '
     r'466 GiB of memory'),
    ({'certificate': '{hull_samples: 1.0e9}'}, r'certificate.hull_samples must be an integer'),
    ({'certificate': '{uncertainty_samples: 5000}'},
     r'certificate.uncertainty_samples must be an integer in \[0, 1,000\]'),
    ({'certificate': '{hull_samples: 100000, uncertainty_samples: 20}'},
     r'2,300,000 closed loops, more than 1,000,000'),
    ({'certificate': '{seed: -1}'}, r'certificate.seed must be an integer'),
    ({'certificate': '{hull: 10}'}, r'certificate must be a mapping of hull_samples, seed, '
                                    r'uncertainty_samples'),
    ({'lambda': '{search: [1.8, 10.0], grid: 51}'},
     r'lambda.grid must be an integer in \[2, 50\] \(each point an LMI solve\), got 51'),
])
def test_cli_refuses_sample_counts_beyond_the_stated_limits_before_any_solve(
        tmp_path, config_dir, capsys, overrides, message):
    """Sample counts and grid sizes have upper limits (synthesis.design.LIMITS), refused with
    exit 2 before the design starts: a billion hull samples would need hundreds of GiB, a
    lambda grid of 1e8 points as many LMI solves."""
    import re
    import time
    cfg = _config(tmp_path, config_dir, **{'lambda': '{value: 1.4}', **overrides})
    t0 = time.monotonic()
    assert main([str(cfg)]) == 2
    err = capsys.readouterr().err
    assert 'config refused' in err and re.search(message, err), err
    assert time.monotonic() - t0 < 30 and not (tmp_path / 'out.json').exists()


def test_cli_refuses_an_extends_cycle_or_chain_too_deep_naming_the_files(tmp_path, capsys):
    from pftc_ros.synthesis.design import LIMITS
    (tmp_path / 'a.yaml').write_text('extends: b.yaml\nname: a\n')
    (tmp_path / 'b.yaml').write_text('extends: a.yaml\n')
    (tmp_path / 'self.yaml').write_text('extends: self.yaml\n')
    for i in range(LIMITS['extends'] + 1):
        (tmp_path / f'd{i}.yaml').write_text(f'extends: d{i + 1}.yaml\n')
    (tmp_path / f'd{LIMITS["extends"] + 1}.yaml').write_text('name: deep\n')
    assert main([str(tmp_path / 'a.yaml')]) == 2
    err = capsys.readouterr().err
    assert (f'extends cycle: {tmp_path / "a.yaml"} -> {tmp_path / "b.yaml"} -> '
            f'{tmp_path / "a.yaml"}') in err, err
    assert main([str(tmp_path / 'self.yaml')]) == 2
    assert f'extends cycle: {tmp_path / "self.yaml"} -> {tmp_path / "self.yaml"}' in \
        capsys.readouterr().err
    assert main([str(tmp_path / 'd0.yaml')]) == 2
    assert f'extends chain deeper than {LIMITS["extends"]} files' in capsys.readouterr().err


def test_cli_checks_its_output_first_and_replaces_only_a_gains_file(tmp_path, config_dir,
                                                                    admire, capsys):
    """An output under a device or a file is refused before the design (exit 2); an existing
    file that is no gains file is not replaced (exit 2, unchanged) unless --overwrite; a gains
    file there (the design run again) is replaced."""
    cfg = _config(tmp_path, config_dir, **{'lambda': '{value: 1.4}'})
    plain = tmp_path / 'notes.txt'
    plain.write_text('my notes')
    for output, said in (('/dev/full/g.json', '/dev/full is a character device'),
                         (str(plain / 'g.json'), 'is a regular file, not a folder'),
                         (str(plain), 'exists and is not a gains file')):
        assert main([str(cfg), '-o', output]) == 2
        err = capsys.readouterr().err
        assert 'config refused' in err and said in err, err
    assert plain.read_text() == 'my notes'
    assert main([str(cfg), '-o', str(plain), '--overwrite']) == 0
    assert load_gains(plain, admire).method == 'theorem1'
    assert main([str(cfg), '-o', str(plain)]) == 0          # a gains file: replaced


def test_cli_on_a_full_disk_exits_1_leaving_the_old_file_and_no_temporary(tmp_path, config_dir,
                                                                          monkeypatch, capsys):
    import errno
    import os

    from pftc_ros.synthesis import gains as gains_module
    cfg = _config(tmp_path, config_dir, **{'lambda': '{value: 1.4}'})
    assert main([str(cfg)]) == 0
    before = (tmp_path / 'out.json').read_bytes()

    def full(*_a, **_k):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    monkeypatch.setattr(gains_module.json, 'dump', full)
    capsys.readouterr()
    assert main([str(cfg)]) == 1
    err = capsys.readouterr().err
    assert 'the gains file was not written' in err and 'No space left on device (ENOSPC)' in err
    assert str(tmp_path / 'out.json') in err and 'Traceback' not in err, err
    assert (tmp_path / 'out.json').read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ['design.yaml', 'out.json']
