"""A campaign's results on disk: one Parquet file per chunk, each naming its campaign, its chunk
and its sample range and carrying a checksum of its rows, so that a resumed campaign takes only
chunks that are its own, in their place and intact, and the rows it reports are unique.

A chunk file `chunks/<chunk id>.parquet` holds in its schema metadata:

    pftc_campaign     the campaign's fingerprint (file, model and gains files)
    pftc_chunk        the chunk id (campaign.execute.Task.id) the rows belong to
    pftc_samples      "first:last", the chunk's sample range [first, last)
    pftc_rows_sha256  SHA-256 over the rows as Python values (column names sorted, each row's
                      values in that order, repr'd: exact for floats, NaN included), in file
                      order

On resume (audit) a file that is not a complete, intact chunk of this campaign's plan in its
own place is set aside into `set_aside/` beside `chunks/`, with the reason in its name and in
the message, never deleted, and its chunk is run again. Heavy imports (pyarrow, pandas) are
inside the functions: the module is imported by the campaign command, which a worker need not
pay for before its first chunk.
"""
from __future__ import annotations

import hashlib
import os
import time
from dataclasses import dataclass
from pathlib import Path

from admire_sim_ros.files import replaced_whole

FINGERPRINT = b'pftc_campaign'
CHUNK = b'pftc_chunk'
SAMPLES = b'pftc_samples'
CHECKSUM = b'pftc_rows_sha256'
KEY = ('controller', 'sample')


class ChunkError(ValueError):
    """Results on disk that cannot be used, naming the file and why."""


@dataclass(frozen=True)
class SetAside:
    """A chunk file moved out of the way on resume: where it was, where it is, and why."""

    path: Path
    moved_to: Path
    reason: str


def rows_checksum(table) -> str:
    """The rows' checksum of an Arrow table (module docstring): 'sha256:<hex>'."""
    names = sorted(table.column_names)
    h = hashlib.sha256(repr(names).encode())
    for row in table.select(names).to_pylist():
        h.update(repr([row[n] for n in names]).encode())
    return 'sha256:' + h.hexdigest()


def write_chunk(path: Path, table, fingerprint: str, chunk_id: str, first: int, last: int):
    """One chunk's Arrow table as a Parquet file with its metadata (module docstring),
    atomically (a temporary file, then renamed)."""
    import pyarrow.parquet as pq
    meta = {FINGERPRINT: fingerprint.encode(), CHUNK: chunk_id.encode(),
            SAMPLES: f'{first}:{last}'.encode(),
            CHECKSUM: rows_checksum(table).encode()}
    table = table.replace_schema_metadata(meta)
    with replaced_whole(path) as tmp:     # a full disk: no half chunk left beside the others
        pq.write_table(table, tmp)


def _problem(path: Path, fingerprint: str, tasks: dict, per_sample: int) -> str | None:
    """Why the file at `path` is not a usable chunk of this campaign, or None when it is."""
    import pyarrow.parquet as pq
    try:
        meta = pq.read_schema(path).metadata or {}
    except Exception as exc:                       # not Parquet, truncated, unreadable
        return f'unreadable ({type(exc).__name__})'
    if meta.get(FINGERPRINT, b'').decode() != fingerprint:
        return 'of another campaign'
    chunk_id = meta.get(CHUNK, b'').decode()
    if chunk_id not in tasks:
        return f'names chunk {chunk_id!r}, not one of this campaign\'s plan'
    if chunk_id != path.stem:
        return f'misplaced: holds chunk {chunk_id}'
    first, last = tasks[chunk_id]
    if meta.get(SAMPLES, b'').decode() != f'{first}:{last}':
        return 'its sample range is not its chunk\'s'
    try:
        table = pq.read_table(path)
        df = table.to_pandas()
    except Exception as exc:
        return f'corrupted ({type(exc).__name__})'
    if rows_checksum(table) != meta.get(CHECKSUM, b'').decode():
        return 'corrupted (its rows do not match their checksum)'
    samples = df['sample']
    if (len(df) != (last - first) * per_sample or samples.min() < first or samples.max() >= last
            or df.duplicated(list(KEY)).any()):
        return 'its rows are not one per controller and sample of its range'
    return None


def audit(chunk_dir: Path, fingerprint: str, tasks: dict, per_sample: int):
    """The chunk files of `chunk_dir` that are complete, intact chunks of this campaign in their
    own place (a set of chunk ids), and the others set aside (a list of SetAside). `tasks`
    maps chunk id -> (first, last) sample; `per_sample` is the rows per sample (controllers)."""
    done, aside = set(), []
    stamp = time.strftime('%Y%m%dT%H%M%S')
    for p in sorted(chunk_dir.glob('*.parquet')):
        reason = _problem(p, fingerprint, tasks, per_sample)
        if reason is None:
            done.add(p.stem)
            continue
        dest_dir = chunk_dir.parent / 'set_aside'
        dest_dir.mkdir(exist_ok=True)
        tag = ''.join(ch if ch.isalnum() else '_' for ch in reason.split(' (')[0].split(':')[0])
        dest = dest_dir / f'{p.stem}.{stamp}.{tag.strip("_")}.parquet'
        os.replace(p, dest)
        aside.append(SetAside(p, dest, reason))
    return done, aside


def read_results(out_dir: Path):
    """Every chunk's rows as one pandas DataFrame sorted by controller and sample; raises
    ChunkError when two rows share a controller and sample (chunks mixed by hand)."""
    import pandas as pd
    import pyarrow.parquet as pq
    files = sorted((Path(out_dir) / 'chunks').glob('*.parquet'))
    if not files:
        return pd.DataFrame()
    df = pd.concat([pq.read_table(p).to_pandas() for p in files], ignore_index=True)
    dup = df.duplicated(list(KEY), keep=False)
    if dup.any():
        first = df[dup].iloc[0]
        raise ChunkError(f'{out_dir}/chunks: {int(dup.sum())} rows share a controller and sample '
                         f'(e.g. {first["controller"]} sample {first["sample"]}); run the '
                         f'campaign with --resume to check and set aside the chunks at fault')
    return df.sort_values(list(KEY)).reset_index(drop=True)
