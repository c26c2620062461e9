"""The shared memory a killed node leaves behind, found and removed.

Fast DDS's shared-memory transport keeps each participant's buffers in a segment under /dev/shm
(a tmpfs: it takes RAM), `fastrtps_<16 characters>`, beside a lock file `<segment>_el` that its
process holds locked (flock) while it lives. A process that ends normally removes both; one
that is killed (SIGKILL: the lanes bench, a respawn, a crash) cannot, and its segment stays,
about 0.55 MB, until someone removes it. A segment's name is random, so no later participant
takes it over: on a machine that runs kill campaigns they pile up by the hundred. (The ports,
`fastrtps_port<number>`, are another matter: a participant that opens a port whose owner died
checks its lock the same way and makes it new, so they do not pile up, and they are left to
Fast DDS.)

A segment is stale when it is this user's, older than `MIN_AGE` s (a participant being created
has its files before it locks them), and its lock file is not locked. The sweep takes the lock
itself (non-blocking: a live owner's lock refuses it), checks that the file it locked is still
the one at that name, removes the segment and then the lock file while holding the lock, so
that no participant can take it up in between; it never waits for a lock and touches nothing
else. Fast DDS's own `fastdds shm clean` does the same for segments; the PyPI wheels do not
carry it.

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
#: a segment's lock file: the segment's name, then _el
LOCK_FILE = re.compile(r'^(fastrtps_[0-9a-z]{16})_el$')
#: files younger than this (s) are never taken for stale: a participant being created
MIN_AGE = 10.0


@dataclass
class Sweep:
    """What a clean found: the stale files (removed unless it was a dry run), their bytes, and
    the segments left (held by a live process, another user's, or too young)."""
    removed: list
    bytes: int
    in_use: int

    def summary(self) -> str:
        return (f'{len(self.removed)} stale Fast DDS shared-memory files '
                f'({self.bytes / 1e6:.1f} MB) of processes that were killed; {self.in_use} '
                f'segments in use left alone')


def _stale(folder: Path, base: str, now: float, min_age: float, remove: bool):
    """The files of segment `base` ([segment, lock file], those there) with their sizes when
    it is stale - removed when `remove` - else None."""
    lock, segment = folder / f'{base}_el', folder / base
    try:
        fd = os.open(lock, os.O_RDONLY | os.O_NOFOLLOW)
    except OSError:
        return None
    try:
        st = os.fstat(fd)
        if st.st_uid != os.geteuid() or now - st.st_mtime < min_age:
            return None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            return None                                   # a live process holds it
        try:
            there = os.lstat(lock)
            if (there.st_ino, there.st_dev) != (st.st_ino, st.st_dev):
                return None                               # replaced since it was opened
            files = []
            try:
                seg = os.lstat(segment)
                if seg.st_uid != os.geteuid() or now - seg.st_mtime < min_age:
                    return None
                files.append((segment, seg.st_size))
            except FileNotFoundError:
                pass
            files.append((lock, st.st_size))
            if remove:
                for p, _ in files:                        # the lock file last
                    p.unlink(missing_ok=True)
            return files
        finally:
            fcntl.flock(fd, fcntl.LOCK_UN)
    except OSError:
        return None
    finally:
        os.close(fd)


def clean(folder=SHM_FOLDER, dry_run: bool = False, min_age: float = MIN_AGE) -> Sweep:
    """Remove the stale segments of `folder` (module docstring); with dry_run, only say which.
    """
    folder = Path(folder)
    now = time.time()
    try:
        names = os.listdir(folder)
    except OSError:
        return Sweep([], 0, 0)
    removed, size, left = [], 0, 0
    for base in sorted({m.group(1) for m in map(LOCK_FILE.match, names) if m}):
        files = _stale(folder, base, now, min_age, remove=not dry_run)
        if files is None:
            left += 1
            continue
        removed += [p for p, _ in files]
        size += sum(n for _, n in files)
    return Sweep(removed, size, left)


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
