"""The project's files: JSON and YAML read with errors that name the file; files written whole
(replaced atomically, no half file left on a failure); the output paths of a program checked
before it starts; write failures (a full disk) described."""
from __future__ import annotations

import contextlib
import errno
import json
import os
import secrets
import stat
import tempfile
from pathlib import Path

import yaml


def read_document(path, error: type, kind: str):
    """Parse `path` (JSON if it ends in .json, YAML otherwise).

    Raises `error` (a ValueError subclass) saying "<path>: <kind> not found" or "<path>: not
    valid JSON/YAML (...)".
    """
    path = Path(path)
    is_json = path.suffix == '.json'
    try:
        text = path.read_text()
        return json.loads(text) if is_json else yaml.safe_load(text)
    except FileNotFoundError:
        raise error(f'{path}: {kind} not found') from None
    except (json.JSONDecodeError, yaml.YAMLError, UnicodeDecodeError) as exc:
        raise error(f'{path}: not valid {"JSON" if is_json else "YAML"} ({exc})') from None


@contextlib.contextmanager
def replaced_whole(path):
    """`with replaced_whole(path) as tmp:` write the new content to `tmp`, a temporary file
    beside `path` (a name of its own: two writers do not clash); when the block ends it
    replaces `path` in one rename, so that a reader sees the old file or the new one, never
    half of one. When making the temporary file, the block or the rename fails (a full disk,
    a missing folder, Ctrl-C) the temporary file is removed and the exception goes on, an
    OSError naming `path`. The file gets the mode open() would give it (0666 less the umask:
    created by the kernel with it, the process's umask never changed, which other threads of
    the process would see)."""
    path = Path(path)
    tmp, candidate = None, None
    try:
        for _ in range(100):
            candidate = path.with_name(f'.{path.name}.{secrets.token_hex(4)}.tmp')
            try:
                os.close(os.open(candidate, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
            except FileExistsError:
                continue
            tmp = candidate
            break
        else:
            raise OSError(errno.EEXIST, 'no free temporary name beside it')
        yield tmp
        os.replace(tmp, path)
    except BaseException as exc:
        if tmp is not None:
            tmp.unlink(missing_ok=True)
        if isinstance(exc, OSError) and exc.filename in (None, str(candidate), str(path)):
            exc.filename, exc.filename2 = str(path), None     # not the temporary file's name
        raise


# --- the files a run writes: checked before anything starts, and their write failures --------

#: errno values of a write that the file system refused for want of room or of a working
#: device: the program says what it saved and ends, instead of a traceback
WRITE_FAILURES = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EIO, errno.EFBIG, errno.EROFS})
OUTPUT_RULE = 'an output must be a regular file (or a folder) in a folder this user can write'


def file_kind(mode: int) -> str:
    """What a file of st_mode `mode` is, in words."""
    for test, word in ((stat.S_ISDIR, 'folder'), (stat.S_ISREG, 'regular file'),
                       (stat.S_ISCHR, 'character device'), (stat.S_ISBLK, 'block device'),
                       (stat.S_ISFIFO, 'FIFO'), (stat.S_ISSOCK, 'socket'),
                       (stat.S_ISLNK, 'symbolic link')):
        if test(mode):
            return word
    return 'special file'


def _existing_ancestor(path: Path) -> Path:
    """The nearest folder above `path` that exists (or whatever file is there instead)."""
    for parent in path.absolute().parents:
        if os.path.lexists(parent):
            return parent
    return Path('/')


def output_problem(path, *, folder=False) -> str | None:
    """Why `path` cannot be created and written, or None: checked before a program starts
    its work, so that nothing is written for a run that could not keep its results.

    Refused: a path that is a folder (or, with folder=True, anything but a folder), a device,
    a FIFO or a socket; one under a file that is no folder (/dev/full/x); one whose nearest
    existing folder does not take new files (a read-only mount, /proc, no permission), which
    is found by creating and at once removing an empty probe file there. The message names
    the path and what is wrong, and says what is accepted (OUTPUT_RULE)."""
    path = Path(path)
    try:
        st = os.stat(path)
    except OSError as exc:              # ENOTDIR: a file where a folder should be (below)
        if exc.errno not in (errno.ENOENT, errno.ENOTDIR):
            return f'{path}: {exc.strerror}; {OUTPUT_RULE}'
        st = None
    if st is not None:
        kind = file_kind(st.st_mode)
        if kind != ('folder' if folder else 'regular file'):
            return f'{path} is a {kind}; {OUTPUT_RULE}'
        where = path if folder else path.parent
    else:
        where = _existing_ancestor(path)
    try:
        wst = os.stat(where)
    except OSError as exc:
        return f'{path}: {where}: {exc.strerror}; {OUTPUT_RULE}'
    if not stat.S_ISDIR(wst.st_mode):
        return f'{path}: {where} is a {file_kind(wst.st_mode)}, not a folder; {OUTPUT_RULE}'
    return _probe(path, where)


def _probe(path: Path, where: Path) -> str | None:
    """None when a file can be created in the folder `where` (an empty one, removed at once)."""
    try:
        fd, probe = tempfile.mkstemp(prefix='.pftc-probe-', dir=where)
    except OSError as exc:
        return f'{path}: {where} does not take new files ({exc.strerror}); {OUTPUT_RULE}'
    os.close(fd)
    os.unlink(probe)
    return None


def is_write_failure(exc: BaseException) -> bool:
    """Whether `exc` is an OSError of WRITE_FAILURES (a full disk, a device error)."""
    return isinstance(exc, OSError) and exc.errno in WRITE_FAILURES


def failure_words(exc: OSError) -> str:
    """'<what the system said> (<errno name>)': 'No space left on device (ENOSPC)'."""
    name = errno.errorcode.get(exc.errno or 0, '')
    return f'{exc.strerror or exc}' + (f' ({name})' if name else '')


def write_failure(path, exc: OSError) -> str:
    """'<path>: <what the system said> (<errno name>)', for a message about a failed write."""
    return f'{path}: {failure_words(exc)}'
