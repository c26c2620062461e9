"""The fault injector's book of faults and its audit log, ROS-free.

The book holds every fault of a run by id: the scenario file's (loaded at start-up, marked as
such, not clearable) and the injected ones. A request is checked as a whole before anything
changes (admire_sim_ros.actuators.validate_fault, the validator the CLI, the scenario loader
and the actuators use too), then against the faults held on the same actuators; a refusal
names the field and changes nothing. Faults that ended more than `prune_after` s ago are
dropped from the book when a request comes (they can no longer conflict with anything: a new
fault cannot start in the past). The conflict check looks only at the faults of the actuators
named, kept per actuator sorted by start: one bisection per actuator.
"""
from __future__ import annotations

import bisect
import datetime
import heapq
import json
import math
from typing import NamedTuple

from admire_sim_ros.actuators import MAX_FAULTS, PERMANENT, FaultSpecError, check_conflicts, validate_fault
from admire_sim_ros.aircraft.linear_model import INPUT_NAMES
from admire_sim_ros.checks import is_number
from admire_sim_ros.voting import MAX_LANES, lane_type, validate_lane_fault

#: The largest fault id: a FaultList's ids are uint32.
MAX_ID = 2 ** 32 - 1
#: validator field -> InjectFault request field
REQUEST_FIELDS = {'start': 'start_time'}
DISABLED = 'injection_enabled: injection is disabled (parameter injection_enabled is false)'


class Outcome(NamedTuple):
    """The answer to one request: ok, a message (for a refusal: 'field: reason'), the ids
    created or cleared, and the failing field (None when accepted)."""

    ok: bool
    message: str
    ids: tuple = ()
    field: str | None = None


def _refuse(field: str, reason: str) -> Outcome:
    return Outcome(False, f'{field}: {reason}', (), field)


def _channel(fault) -> int:
    """Where a fault may overlap another: its actuator, or (a lane's command fault) its lane's
    own surface."""
    lane = lane_type(fault.type)
    return fault.actuator + (0 if lane is None else len(INPUT_NAMES) * (1 + lane[0]))


class FaultRegistry:
    """The injector's book: every fault of the run by id, the requests that change it.

    Parameters
    ----------
    limit : float
        The actuators' position limit (rad): a hardover's value must be within it.
    enabled : bool
        Whether requests are served (False: every request is refused, named as such).
    prune_after : float
        Seconds after its end that a fault is dropped from the book.
    max_faults : int
        The most faults the book holds.
    """

    def __init__(self, limit: float, enabled: bool = True, prune_after: float = 1.0,
                 max_faults: int = MAX_FAULTS):
        self.limit = limit
        self.enabled = enabled
        self.prune_after = prune_after
        self.max_faults = max_faults
        self.faults = {}                                   # id -> ActuatorFault
        self.scheduled = set()                             # ids from the scenario file
        # per actuator, the faults held sorted by start: they never overlap (every addition is
        # checked), so they are sorted by end too and one bisection finds the only candidate
        # for an overlap
        # (a lane's command faults are a channel of their own per lane and surface: they do
        # not overlap an actuator's faults, which act on the surface itself)
        self._starts = [[] for _ in range(len(INPUT_NAMES) * (1 + MAX_LANES))]
        self._ids = [[] for _ in range(len(INPUT_NAMES) * (1 + MAX_LANES))]
        self._ends = []                                    # heap of (end, id), for pruning
        self.next_id = 1

    # --- the book --------------------------------------------------------------------------
    def _add(self, fault, scheduled=False, i=None) -> int:
        if i is None:
            i = self.next_id
        self.next_id = max(self.next_id, i + 1)
        self.faults[i] = fault
        a = _channel(fault)
        j = bisect.bisect_right(self._starts[a], fault.start)
        self._starts[a].insert(j, fault.start)
        self._ids[a].insert(j, i)
        heapq.heappush(self._ends, (fault.end, i))
        if scheduled:
            self.scheduled.add(i)
        return i

    def _remove(self, i):
        fault = self.faults.pop(i)
        a = _channel(fault)
        j = self._ids[a].index(i, bisect.bisect_left(self._starts[a], fault.start))
        del self._starts[a][j], self._ids[a][j]
        self.scheduled.discard(i)

    def overlapping(self, fault):
        """The id of a held fault overlapping `fault` on its actuator, or None."""
        a = _channel(fault)
        j = bisect.bisect_left(self._starts[a], fault.end)      # held faults starting before its end
        if j == 0:
            return None
        i = self._ids[a][j - 1]                                 # the last of them ends last
        return i if self.faults[i].end > fault.start else None

    def prune(self, now: float) -> int:
        """Drop the faults that ended before now - prune_after; returns how many."""
        n = 0
        while self._ends and self._ends[0][0] < now - self.prune_after:
            _, i = heapq.heappop(self._ends)
            if i in self.faults:                                 # not cleared already
                self._remove(i)
                n += 1
        return n

    def origin(self, i) -> str:
        """Whose fault #i is, for a message: the scenario's or injected."""
        return "the scenario's" if i in self.scheduled else 'injected'

    def load(self, faults):
        """The scenario file's faults (already validated by its loader), checked together."""
        check_conflicts(list(self.faults.values()) + list(faults))
        return [self._add(f, scheduled=True) for f in faults]

    def restore(self, faults: dict, scheduled, next_id: int):
        """A book written before (a restarted injector): {id: fault} (already decoded and
        checked together), the ids that are the scenario's, the next id to give."""
        if self.faults:
            raise ValueError('restore() needs an empty book')
        for i in sorted(faults):
            self._add(faults[i], scheduled=i in scheduled, i=i)
        self.next_id = max(self.next_id, next_id)

    # --- requests ----------------------------------------------------------------------------
    def inject(self, actuators, type, value, start_now, start_time, duration, now) -> Outcome:
        """An InjectFault request at time `now` (s): Outcome(ok, message, ids, field)."""
        if not self.enabled:
            return Outcome(False, DISABLED, (), 'injection_enabled')
        if not isinstance(start_now, bool):
            return _refuse('start_now', 'true or false expected')
        if start_now and not (is_number(start_time) and start_time == 0):
            return _refuse('start_time', 'give 0 with start_now (the start is the next '
                                         'control period)')
        start = now if start_now else start_time
        try:
            if lane_type(type) is not None:      # a lane's command fault ('lane2:biased')
                new = validate_lane_fault(actuators, type, start, duration, value, now=now)
            else:
                new = validate_fault(actuators, type, start, duration, value, limit=self.limit,
                                     now=now)
        except FaultSpecError as exc:
            exc = exc.renamed(REQUEST_FIELDS)
            return _refuse(exc.field, exc.reason)
        self.prune(now)
        if len(self.faults) + len(new) > self.max_faults:
            return _refuse('actuators', f'the book is full ({len(self.faults)} faults held, at '
                                        f'most {self.max_faults}); clear some first')
        for f in new:
            i = self.overlapping(f)
            if i is not None:
                held = self.faults[i]
                end = 'for good' if held.end == PERMANENT else f'to {held.end:g} s'
                return _refuse('actuators', f'{f.actuator_name} holds #{i}, {self.origin(i)} '
                                            f'{held.type} from {held.start:g} s {end}, '
                                            f'overlapping this {f.type}; refused ' + (
                                                '(the scenario\'s faults cannot be cleared: '
                                                'choose another time or surface)'
                                                if i in self.scheduled else
                                                f'(clear #{i} first, or choose another time)'))
        ids = tuple(self._add(f) for f in new)
        names = ', '.join(f.actuator_name for f in new)
        d = new[0].duration
        when = (f'from {new[0].start:.3f} s (its aircraft\'s latest state: in force from the '
                f'first period the actuators integrate after the list reaches them)'
                if start_now else f'from {new[0].start:.3f} s')
        return Outcome(True, f'{type} on {names} {when}' +
                       (' (permanent)' if d == PERMANENT else f' for {d:g} s'), ids)

    def clear(self, ids, all=False, now=0.0) -> Outcome:
        """A ClearFaults request: the ids given, or (all) every injected fault. Atomic: any
        id unknown, given twice or the scenario's refuses the whole request."""
        if not self.enabled:
            return Outcome(False, DISABLED, (), 'injection_enabled')
        ids = list(ids)
        if len(ids) > self.max_faults:
            return _refuse('fault_ids', f'{len(ids)} ids; at most {self.max_faults}')
        if all and ids:
            return _refuse('fault_ids', 'give ids or all, not both')
        if not all and not ids:
            return _refuse('fault_ids', 'no id given; give the ids to clear, or all: true to '
                                        'clear every injected fault')
        if all:
            targets = [i for i in self.faults if i not in self.scheduled]
        else:
            seen, twice = set(), []
            for i in ids:
                (twice.append if i in seen else seen.add)(i)
            if twice:
                return _refuse('fault_ids', f'given twice: {sorted(set(twice))[:10]}; nothing '
                                            f'cleared')
            unknown = [i for i in ids if i not in self.faults]
            if unknown:
                return _refuse('fault_ids', f'unknown {unknown[:10]} (never given, cleared or '
                                            f'ended and dropped); held: '
                                            f'{sorted(self.faults)[:20]}; nothing cleared')
            theirs = [i for i in ids if i in self.scheduled]
            if theirs:
                return _refuse('fault_ids', f'{theirs[:10]} are the scenario file\'s faults, '
                                            f'which cannot be cleared; nothing cleared')
            targets = ids
        for i in targets:
            self._remove(i)
        return Outcome(True, f'cleared {len(targets)} fault(s) at {now:.3f} s', tuple(targets))

    def describe(self, limit=20):
        """One line per fault held (the first `limit`, then how many more)."""
        lines = []
        for i, f in sorted(self.faults.items())[:limit]:
            lines.append(f'#{i} {f.actuator_name} {f.type}' +
                         (f' {f.value:g}' if f.value is not None else '') +
                         f' from {f.start:.3f} s' +
                         ('' if f.end == PERMANENT else f' to {f.end:.3f} s') +
                         (' (scenario)' if i in self.scheduled else ''))
        if len(self.faults) > limit:
            lines.append(f'... and {len(self.faults) - limit} more')
        return lines


# --- the audit log --------------------------------------------------------------------------

MAX_STRING = 48          # characters of a string field kept in an audit line
MAX_ITEMS = 16           # items of a list field kept
MAX_MESSAGE = 300        # characters of the outcome's message kept
MAX_LINE = 2000          # no audit line is longer


def bounded(value, length=MAX_STRING):
    """A request field made safe for one bounded audit line: long strings and lists cut (with
    their true size noted), non-finite floats as strings."""
    if isinstance(value, str):
        return value if len(value) <= length else f'{value[:length]}...({len(value)} chars)'
    if isinstance(value, float):
        return value if math.isfinite(value) else repr(value)
    if isinstance(value, (list, tuple)) or hasattr(value, 'tolist'):
        items = list(value)
        out = [bounded(v, length) for v in items[:MAX_ITEMS]]
        if len(items) > MAX_ITEMS:
            out.append(f'...({len(items)} items)')
        return out
    if isinstance(value, (bool, int)) or value is None:
        return value
    return bounded(repr(value), length)


class AuditLog:
    """One JSON line per request, accepted or refused, at most MAX_LINE characters: the time
    of the aircraft (t, s) and of the wall, the operation, the request (fields bounded), the
    outcome, the failing field, the message and the ids. Written to `path` (appended, flushed
    per line) or, with no path, to `sink` (e.g. the node's logger)."""

    def __init__(self, path: str = '', sink=None):
        self.path = path
        self.file = open(path, 'a', buffering=1, encoding='utf-8') if path else None
        self.sink = sink
        self.lines = 0

    def record(self, t: float, op: str, request: dict, outcome: Outcome):
        """Log one request and its outcome at aircraft time t (s); returns the line."""
        entry = {'t': round(t, 6),
                 'wall': datetime.datetime.now(datetime.timezone.utc).isoformat(
                     timespec='milliseconds'),
                 'op': op, 'request': {k: bounded(v) for k, v in request.items()},
                 'outcome': 'accepted' if outcome.ok else 'refused', 'field': outcome.field,
                 'message': outcome.message[:MAX_MESSAGE],
                 'ids': bounded(list(outcome.ids))}
        line = json.dumps(entry, ensure_ascii=False)
        if len(line) > MAX_LINE:               # escaped control characters: cut harder
            entry['request'] = {k: bounded(v, 8) for k, v in request.items()}
            line = json.dumps(entry, ensure_ascii=False)
        if len(line) > MAX_LINE:
            entry['request'] = '(too large to log)'
            line = json.dumps(entry, ensure_ascii=False)
        self.lines += 1
        if self.file is not None:
            self._write(line)
        elif self.sink is not None:
            self.sink(line)
        return line

    def _write(self, line: str):
        """One line to the file; a write the disk refuses (full, failing) sends this line and
        every later one to `sink` instead, saying so once: the injector goes on serving, and
        no request goes unaudited."""
        try:
            self.file.write(line + '\n')
            return
        except OSError as exc:
            file, self.file = self.file, None
            try:
                file.close()
            except OSError:
                pass
            why = f'{self.path}: {exc.strerror or exc}'
        if self.sink is not None:
            self.sink(f'audit file not written from here on ({why}); its lines follow here')
            self.sink(line)

    def close(self):
        """Close the log's file (if it writes to one)."""
        if self.file is not None:
            self.file.close()
            self.file = None
