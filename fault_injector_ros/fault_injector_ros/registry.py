"""The fault injector's book of faults, ROS-free: validates requests, refuses conflicts, and
keeps the faults (by id) that the actuators node applies.

Every request is checked as a whole before anything changes: unknown actuator or type, a value
missing, NaN or out of range for the type, a start in the past, a negative or non-finite
duration, injection disabled, or an overlap with a fault already held on the same actuator are
answered (False, reason naming the field) and change nothing.
"""
from __future__ import annotations

import math
from dataclasses import replace

from admire_sim_ros.actuators import (ActuatorFault, FaultSpecError, check_conflicts,
                                      make_faults)


class FaultRegistry:
    def __init__(self, limit: float, enabled: bool = True):
        self.limit = limit
        self.enabled = enabled
        self.faults = {}            # id -> ActuatorFault
        self.next_id = 1

    def inject(self, actuators, type, value, start_now, start_time, duration, now):
        """Returns (success, message, ids)."""
        if not self.enabled:
            return False, 'injection is disabled (parameter injection_enabled is false)', []
        if isinstance(actuators, str) or not all(isinstance(a, str) for a in actuators):
            return False, 'actuators: a list of names is expected', []
        if not isinstance(start_now, bool):
            return False, 'start_now: true or false expected', []
        for name, v in (('value', value), ('start_time', start_time), ('duration', duration)):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                return False, f'{name}: a finite number is expected, got {v!r}', []
        if duration < 0:
            return False, f'duration: must be >= 0 s (0 for a permanent fault), got {duration}', []
        start = now if start_now else float(start_time)
        if not start_now and start < now:
            return False, f'start_time: {start} s is in the past (now {now:.3f} s)', []
        kwargs = {}
        if type in ('loss_of_effectiveness', 'hardover'):
            kwargs['value'] = float(value)
        elif value != 0:
            return False, f'value: a {type} fault takes no value (give 0), got {value}', []
        try:
            new = make_faults(list(actuators), type, start, duration or None, limit=self.limit,
                              now=now, **kwargs)
        except FaultSpecError as exc:
            text = str(exc)
            field = ('duration' if text.startswith('duration') else
                     'start_time' if text.startswith('start') else
                     'type' if 'fault type' in text else
                     'value' if 'value' in text else 'actuators')
            return False, f'{field}: {exc}', []
        try:
            check_conflicts(list(self.faults.values()) + list(new))
        except FaultSpecError as exc:
            return False, f'actuators: {exc}', []
        ids = []
        for f in new:
            self.faults[self.next_id] = f
            ids.append(self.next_id)
            self.next_id += 1
        names = ', '.join(f.actuator_name for f in new)
        return True, f'{type} on {names} from {start:.3f} s' + (
            f' for {duration} s' if duration else ' (permanent)'), ids

    def clear(self, ids, now):
        """Clear the given faults (all when ids is empty): (success, message, count)."""
        if not self.enabled:
            return False, 'injection is disabled (parameter injection_enabled is false)', 0
        ids = list(ids)
        unknown = [i for i in ids if i not in self.faults]
        if unknown:
            return False, f'fault_ids: unknown {unknown}; held: {sorted(self.faults)}', 0
        targets = ids or list(self.faults)
        for i in targets:
            del self.faults[i]
        return True, f'cleared {len(targets)} fault(s) at {now:.3f} s', len(targets)

    def load(self, faults):
        """Scheduled faults (e.g. from a scenario file), checked for conflicts."""
        check_conflicts(list(self.faults.values()) + list(faults))
        for f in faults:
            self.faults[self.next_id] = replace(f)
            self.next_id += 1

    def describe(self):
        return [f'#{i} {f.actuator_name} {f.type}' + (f' {f.value:g}' if f.value is not None else '')
                + f' from {f.start:.3f} s' + ('' if math.isinf(f.end) else f' to {f.end:.3f} s')
                for i, f in sorted(self.faults.items())]


def to_fault(actuator: int, type: str, start: float, end: float, value: float) -> ActuatorFault:
    duration = None if math.isinf(end) else end - start
    return ActuatorFault(int(actuator), type, float(start), duration,
                         float(value) if type in ('loss_of_effectiveness', 'hardover') else None)
