"""A campaign's results on disk are never lost or silently wrong: an unreachable scheduler
leaves the previous results as they were; on resume a chunk with changed bytes, a chunk copied
over another and a chunk of another campaign are found, named, set aside (not deleted) and run
again, to the same rows; rows shared by two chunks are refused."""
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pyarrow.parquet as pq
import pytest
import yaml

from pftc_ros.campaign import chunks
from pftc_ros.campaign import execute as cp
from pftc_ros.cli.campaign import main

ROOT = Path(__file__).resolve().parents[1]


def _config(tmp_path, config_dir, seed=1) -> Path:
    data = yaml.safe_load((config_dir / 'campaigns' / 'faults.yaml').read_text())
    base = str(config_dir / 'campaigns')
    data['model'] = os.path.join(base, data['model'])
    data['aero_schedule'] = os.path.join(base, data['aero_schedule'])
    data['controllers'] = [os.path.join(base, c) for c in data['controllers']][:2]
    data.update(name='chunks', samples=8, chunk_size=2, seed=seed)
    data['run']['duration'] = 2.0
    data['uncertainty']['kind'] = 'none'
    data['faults']['onset'] = {'uniform': [0.5, 1.0]}
    data['faults']['duration'] = {'uniform': [0.2, 0.5]}
    data['manoeuvre']['start'] = {'uniform': [0.2, 0.5]}
    data['manoeuvre']['width'] = {'uniform': [0.3, 1.0]}
    data['score']['return_within'] = 1.0
    path = tmp_path / f'chunks_seed{seed}.yaml'
    path.write_text(yaml.safe_dump(data))
    return path


def _run(cfg, out, *extra) -> int:
    return main([str(cfg), '--direct', '--no-report', '-q', '--output-dir', str(out), *extra])


@pytest.fixture(scope='module')
def reference(tmp_path_factory, config_dir):
    tmp = tmp_path_factory.mktemp('chunks')
    cfg = _config(tmp, config_dir)
    assert _run(cfg, tmp / 'ref') == 0
    return tmp, cfg, chunks.read_results(tmp / 'ref' / 'campaign_chunks')


def _fresh(reference, name):
    tmp, cfg, rows = reference
    out = tmp / name
    shutil.copytree(tmp / 'ref', out)
    return cfg, out, out / 'campaign_chunks', rows


def _resume_and_compare(cfg, out, rows, capsys):
    assert _run(cfg, out, '--resume') == 0
    err = capsys.readouterr().err
    again = chunks.read_results(out / 'campaign_chunks')
    pd.testing.assert_frame_equal(again, rows, check_exact=True)
    return err


def test_chunks_name_their_campaign_range_and_rows(reference):
    tmp, cfg, rows = reference
    files = sorted((tmp / 'ref' / 'campaign_chunks' / 'chunks').glob('*.parquet'))
    assert [p.stem for p in files] == [f'samples_{i:08d}' for i in (0, 2, 4, 6)]
    meta = pq.read_schema(files[1]).metadata
    assert meta[b'pftc_chunk'] == b'samples_00000002' and meta[b'pftc_samples'] == b'2:4'
    assert meta[b'pftc_rows_sha256'].decode() == chunks.rows_checksum(pq.read_table(files[1]))
    assert len(rows) == 16 and not rows.duplicated(['controller', 'sample']).any()


def test_bytes_changed_inside_a_data_page_are_found_and_rerun(reference, capsys):
    cfg, out, camp, rows = _fresh(reference, 'zeroed')
    victim = camp / 'chunks' / 'samples_00000004.parquet'
    data = bytearray(victim.read_bytes())
    # inside the first column chunk's data (after the 4-byte magic and the page header)
    data[200:216] = bytes(16)
    victim.write_bytes(bytes(data))
    err = _resume_and_compare(cfg, out, rows, capsys)
    assert 'samples_00000004.parquet: corrupted' in err and 'set aside' in err
    aside = list((camp / 'set_aside').glob('samples_00000004.*.parquet'))
    assert len(aside) == 1 and aside[0].read_bytes() == bytes(data)      # kept, not deleted


def test_a_chunk_copied_over_another_is_found_and_rerun(reference, capsys):
    cfg, out, camp, rows = _fresh(reference, 'copied')
    shutil.copyfile(camp / 'chunks' / 'samples_00000000.parquet',
                    camp / 'chunks' / 'samples_00000002.parquet')
    err = _resume_and_compare(cfg, out, rows, capsys)
    assert 'samples_00000002.parquet: misplaced: holds chunk samples_00000000' in err


def test_a_chunk_of_another_campaign_is_found_and_rerun(reference, tmp_path, config_dir, capsys):
    cfg, out, camp, rows = _fresh(reference, 'foreign')
    other = _config(tmp_path, config_dir, seed=2)
    assert _run(other, tmp_path / 'other') == 0
    shutil.copyfile(tmp_path / 'other' / 'campaign_chunks' / 'chunks' / 'samples_00000006.parquet',
                    camp / 'chunks' / 'samples_00000006.parquet')
    shutil.copyfile(tmp_path / 'other' / 'campaign_chunks' / 'chunks' / 'samples_00000000.parquet',
                    camp / 'chunks' / 'extra.parquet')
    err = _resume_and_compare(cfg, out, rows, capsys)
    assert 'samples_00000006.parquet: of another campaign' in err
    assert 'extra.parquet: of another campaign' in err


def test_rows_shared_by_two_chunks_are_refused(reference):
    cfg, out, camp, rows = _fresh(reference, 'shared')
    shutil.copyfile(camp / 'chunks' / 'samples_00000000.parquet', camp / 'chunks' / 'zz.parquet')
    with pytest.raises(chunks.ChunkError, match='rows share a controller and sample'):
        chunks.read_results(camp)


def test_an_unreachable_scheduler_leaves_the_previous_results(reference):
    cfg, out, camp, rows = _fresh(reference, 'unreachable')
    (camp / 'summary.md').write_text('the previous summary\n')
    before = sorted(p.name for p in (camp / 'chunks').iterdir())
    env = dict(os.environ, DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT='2s',
               PYTHONPATH=os.pathsep.join([str(ROOT / 'admire_sim_ros'), str(ROOT / 'pftc_ros'),
                                           os.environ.get('PYTHONPATH', '')]))
    proc = subprocess.run([sys.executable, '-m', 'pftc_ros.cli.campaign', str(cfg),
                           '--scheduler', 'tcp://127.0.0.1:9', '--no-report', '-q',
                           '--output-dir', str(out)], env=env, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 1, proc.stderr
    assert 'Traceback' not in proc.stderr
    assert sorted(p.name for p in (camp / 'chunks').iterdir()) == before
    assert (camp / 'summary.md').read_text() == 'the previous summary\n'
    pd.testing.assert_frame_equal(chunks.read_results(camp), rows, check_exact=True)


def test_remote_workers_get_the_allocator_settings():
    """A worker of another scheduler (started here without the local cluster's environment)
    runs the allocator plugin once pftc-campaign connects to its scheduler."""
    import logging

    from distributed import LocalCluster
    remote = LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                          dashboard_address=None, silence_logs=logging.ERROR)
    try:
        client, cluster = cp._client(remote.scheduler_address, None)
        try:
            plugins = client.run(lambda dask_worker: sorted(dask_worker.plugins))
        finally:
            client.close()
        assert cluster is None
        (names,) = plugins.values()
        assert 'pftc-allocator' in names
    finally:
        remote.close()
