"""The shared memory a killed node leaves behind, found and removed.

Fast DDS's shared-memory transport keeps each participant's buffers in files under /dev/shm
(a tmpfs: they take RAM): a segment `fastrtps_<16 characters>` per participant and a port
`fastrtps_port<number>` per receiving port, each beside a lock file (`<name>_el` or `<name>_sl`)
that its process holds locked (flock) while it lives. A process that ends normally removes its
segment; one that is killed (SIGKILL: the lanes bench, a respawn, a crash) cannot, and its
segment stays, about 0.6 MB each, until someone removes it. Fast DDS reuses a dead port's files
when a new participant opens that port, but a segment's name is random, so nothing ever does:
on a machine that runs kill campaigns they pile up by the thousand.

A segment or a port is stale when its lock file is not locked: no live process holds it. Such
files are removed (the segment or port, its lock files and a port's `sem.<port>_mutex`), the
others left alone, whoever owns them; files younger than `MIN_AGE` s are passed over too (a
participant being created has its files before it locks them). This is what Fast DDS's own
`fastdds shm clean` does, which the PyPI wheels do not carry.

launch.sh runs it once a run's nodes have ended; by hand:

    .venv/bin/python -m admire_sim_ros.ros.graph.dds_shm [--dry-run] [--if-any] [--folder F]
"""
from __future__ import annotations

import argparse
import fcntl
import os
import re
import sys
import time
from dataclasses import dataclass
from pathlib import Path

SHM_FOLDER = Path('/dev/shm')
#: a segment's or a port's lock file: the name of what it locks, then _el or _sl
LOCK_FILE = re.compile(r'^(fastrtps_(?:[0-9a-z]{16}|port\d{1,5}))_(?:el|sl)$')
#: files younger than this (s) are never taken for stale: a participant being created
MIN_AGE = 10.0


@dataclass
class Sweep:
    """What a clean found: the stale files (removed unless it was a dry run), their bytes, and
    the segments and ports still held by a live process."""
    removed: list
    bytes: int
    in_use: int

    def summary(self) -> str:
        return (f'{len(self.removed)} stale Fast DDS shared-memory files '
                f'({self.bytes / 1e6:.1f} MB) of processes that were killed; {self.in_use} '
                f'segments and ports in use left alone')


def _locked(path: Path) -> bool:
    """Whether a live process holds `path` locked (flock): tried with a non-blocking exclusive
    lock, released at once. A file that is gone or cannot be opened counts as held (nothing is
    removed on a doubt)."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW)
    except OSError:
        return True
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        fcntl.flock(fd, fcntl.LOCK_UN)
        return False
    except OSError:
        return True
    finally:
        os.close(fd)


def stale_files(folder=SHM_FOLDER, min_age: float = MIN_AGE) -> tuple[list[Path], int]:
    """(the stale files in `folder`, how many segments and ports are in use or younger than
    `min_age` s)."""
    folder = Path(folder)
    now = time.time()
    try:
        names = set(os.listdir(folder))
    except OSError:
        return [], 0
    stale, in_use = [], 0
    for base in sorted({m.group(1) for m in map(LOCK_FILE.match, names) if m}):
        locks = [folder / f'{base}_{k}' for k in ('el', 'sl') if f'{base}_{k}' in names]
        files = locks + [folder / n for n in (base, f'sem.{base}_mutex') if n in names]
        try:
            young = any(now - p.lstat().st_mtime < min_age for p in files)
        except OSError:                  # removed meanwhile by its owner
            continue
        if young or any(_locked(p) for p in locks):
            in_use += 1
        else:
            stale += files
    return stale, in_use


def clean(folder=SHM_FOLDER, dry_run: bool = False, min_age: float = MIN_AGE) -> Sweep:
    """Remove the stale files (stale_files) of `folder`; with dry_run, only say which."""
    stale, in_use = stale_files(folder, min_age)
    removed, size = [], 0
    for p in stale:
        try:
            n = p.lstat().st_size
            if not dry_run:
                p.unlink()
        except OSError:
            continue
        removed.append(p)
        size += n
    return Sweep(removed, size, in_use)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='python -m admire_sim_ros.ros.graph.dds_shm',
                                     description='remove the shared memory of Fast DDS '
                                     'participants whose process is gone')
    parser.add_argument('--folder', default=str(SHM_FOLDER))
    parser.add_argument('--dry-run', action='store_true', help='say what would be removed')
    parser.add_argument('--if-any', action='store_true', help='say nothing when nothing is '
                        'stale')
    a = parser.parse_args(argv)
    sweep = clean(a.folder, a.dry_run)
    if sweep.removed or not a.if_any:
        print(('would remove ' if a.dry_run else 'removed ') + sweep.summary())
    return 0


if __name__ == '__main__':
    sys.exit(main())
