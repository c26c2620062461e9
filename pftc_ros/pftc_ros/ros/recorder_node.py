"""pftc-recorder: records a run of the graph and prints its Table 2/3 metrics at the end.

Subscribes to `aero_state`, `reference`, `surface_commands`, `surface_positions` and
`fault_state`, keyed by control period. On shutdown (end of run, Ctrl-C, SIGTERM) it writes
every sample it received to `record_file` (.npz: t, y, y_ref, u_cmd, delta, effectiveness,
attitude) and, with a scenario file, prints the metrics table (pftc_ros.metrics, as pftc-report).
Periods a topic did not deliver stay NaN in the record, and a warning counts them.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from rclpy.node import Node

from admire_sim_ros.ros.ros_util import (ParameterError, aero_state_array, declare,
                                     period_index, run, subscribe_flight,
                                     surfaces_from_joint_state)
from admire_sim_ros.scenario import ScenarioError, load_scenario


class RecorderNode(Node):
    def __init__(self, **kwargs):
        super().__init__('recorder', **kwargs)
        self.record_file = declare(self, 'record_file', 'reports/run.npz', 'where the record goes')
        scenario_file = declare(self, 'scenario_file', 'config/scenarios/scenario1.yaml',
                                'scenario YAML for the metrics ("" for none)')
        self.rate = declare(self, 'control_rate', 100.0, 'control rate, Hz', low=1.0, high=10000.0)
        self.label = declare(self, 'label', 'ROS graph', 'name of the run in the metrics table')
        self.scenario = None
        if scenario_file:
            try:
                self.scenario = load_scenario(scenario_file)
            except ScenarioError as exc:
                raise ParameterError(f'parameter scenario_file: {exc}') from None
        self.period = 1.0 / self.rate
        self.data = {name: {} for name in ('y', 'attitude', 'y_ref', 'u_cmd', 'delta',
                                           'effectiveness')}
        subscribe_flight(self)
        self.closed = False

    def _k(self, msg):
        return period_index(msg.header.stamp, self.period)

    def on_state(self, msg):
        k = self._k(msg)
        self.data['y'][k] = aero_state_array(msg)
        self.data['attitude'][k] = np.array([msg.roll, msg.pitch, msg.yaw, msg.airspeed])

    def on_reference(self, msg):
        self.data['y_ref'][self._k(msg)] = np.array([msg.vector.x, msg.vector.y])

    def on_command(self, msg):
        try:
            self.data['u_cmd'][self._k(msg)] = surfaces_from_joint_state(msg)
        except ValueError:
            pass

    def on_position(self, msg):
        try:
            self.data['delta'][self._k(msg)] = surfaces_from_joint_state(msg)
        except ValueError:
            pass

    def on_faults(self, msg):
        self.data['effectiveness'][self._k(msg)] = np.array(msg.effectiveness)

    def arrays(self):
        """The record as arrays over the periods every topic covered (NaN where one is missing)."""
        ks = sorted(self.data['y'])
        if not ks:
            return None
        n = ks[-1] + 1
        out = {'t': np.arange(n) * self.period}
        widths = {'y': 5, 'attitude': 4, 'y_ref': 2, 'u_cmd': 6, 'delta': 6, 'effectiveness': 6}
        for name, width in widths.items():
            arr = np.full((n, width), np.nan)
            for k, v in self.data[name].items():
                if 0 <= k < n:
                    arr[k] = v
            out[name] = arr
        return out

    def missing(self, rec) -> dict:
        """Periods each topic did not deliver, over the periods the state covers: {array name:
        count}, only where some are missing. The actuators' and the controller's messages of the
        last period follow the plant's last state and never come, so that period is not counted
        for them."""
        gaps = {}
        n = len(rec['t'])
        for name in ('y', 'y_ref', 'u_cmd', 'delta', 'effectiveness'):
            upto = n if name == 'y' else n - 1
            count = int(np.isnan(rec[name][:upto]).all(axis=1).sum())
            if count:
                gaps[name] = count
        return gaps

    def metrics_table(self, rec) -> str:
        from ..metrics import run_metrics
        from ..report import ROWS, format_cell, table_values
        from ..simulate import Result, Run
        s = self.scenario
        n = len(rec['t'])
        # the last period's command and position follow the last state: repeat them
        for name in ('u_cmd', 'delta', 'effectiveness', 'y_ref'):
            a = rec[name]
            for k in range(1, n):
                if np.isnan(a[k]).all():
                    a[k] = a[k - 1]
        y_ref = s.reference(rec['t'])
        res = Result(run=Run(self.label, s, np.zeros((6, 7))), t=rec['t'], x=rec['y'], y=rec['y'],
                     y_ref=y_ref, u_cmd=rec['u_cmd'], delta=rec['delta'], u_eff=rec['delta'],
                     effectiveness=rec['effectiveness'],
                     saturated=np.abs(rec['u_cmd']) > s.actuators.limit, diverged=None)
        m = run_metrics(res)
        v = table_values(m)
        lines = [f'| metric ({self.label}, {s.name}) | normal / failure |', '|---|---|']
        for row, label in ROWS:
            lines.append(f'| {label} | ' + ' / '.join(format_cell(row, x, m.status if i else None)
                                                    for i, x in enumerate(v[row])) + ' |')
        lines.append(f'status after the failure: {m.status}; saturated: '
                     f'{"yes" if m.saturated_normal or m.saturated_failure else "no"}')
        return '\n'.join(lines)

    def close(self):
        if self.closed:
            return
        self.closed = True
        rec = self.arrays()
        if rec is None:
            print('pftc-recorder: nothing was recorded', flush=True)
            return
        path = Path(self.record_file)
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez(path, **rec)
        print(f'pftc-recorder: {len(rec["t"])} samples ({rec["t"][-1]:.2f} s) written to {path}',
              flush=True)
        gaps = self.missing(rec)
        if gaps:
            topics = {'y': 'aero_state', 'y_ref': 'reference', 'u_cmd': 'surface_commands',
                      'delta': 'surface_positions', 'effectiveness': 'fault_state'}
            print('pftc-recorder: WARNING: periods missing (NaN in the record): ' + ', '.join(
                f'{topics[k]} {v}' for k, v in gaps.items()), flush=True)
        t_fail = None if self.scenario is None else self.scenario.failure_time
        if self.scenario is not None and t_fail is not None and rec['t'][-1] <= t_fail:
            print(f'pftc-recorder: no metrics: the run ended at {rec["t"][-1]:.2f} s, before the '
                  f'scenario\'s failure at {t_fail:.2f} s (the table compares before and after '
                  f'it)', flush=True)
        elif self.scenario is not None and len(rec['t']) > 1:
            try:
                print(self.metrics_table(rec), flush=True)
            except (ValueError, IndexError) as exc:
                print(f'pftc-recorder: no metrics: {exc}', flush=True)


def main(args=None):
    return run(RecorderNode, args, drain=True)


if __name__ == '__main__':
    raise SystemExit(main())
