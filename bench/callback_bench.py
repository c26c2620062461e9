#!/usr/bin/env python3
"""What each lockstep node's callback costs for one control period, timed alone.

Builds the plant, actuators, sensors and controller nodes in one process (config/ros/graph.yaml,
no subscribers anywhere) and calls each one's message callback directly with the message it
would receive (the bytes of its raw subscription), publishing included. Two sets of nodes:
`tagged` (the run's key: every message they take is checked, every one they publish sealed;
the messages handed to them are tagged as their peers would tag them) and `untagged`
(allow_unauthenticated: nothing tagged, nothing checked); they take turns, repeat by repeat,
so that a slow minute of the machine falls on both. For each: CPU time (time.process_time,
which other jobs on the machine barely change) and wall time per call, microseconds, the best
of --repeats runs of --periods calls. The messages are built outside the timing.

    .venv/bin/python bench/callback_bench.py [--periods 2000] [--repeats 5] [--auth both]
                                             [--profile plant|actuators|sensors|controller]

--profile also runs that callback (of the tagged nodes, or of --auth's) under cProfile and
prints where its time goes.
"""
import argparse
import os
import tempfile
import time
from pathlib import Path

from ros_env import ros_env

ROOT = Path(__file__).resolve().parents[1]
ALONE = """/**/plant:
  ros__parameters:
    wait_for_subscribers: 0
    duration: 0.0
/**/controller:
  ros__parameters:
    wait_for_subscribers: 0
/**/actuators:
  ros__parameters:
    wait_for_fault_list: false
"""
CASES = (('plant', 'stages in: RK4, telemetry and aero_state out'),
         ('actuators', 'command in: faults, RK4, stages out'),
         ('sensors', 'aero_state in, measured_state out'),
         ('controller', 'measured_state in: law, command out'))


def build(auth, key_file, n):
    """The four nodes (parameters by `auth`) and, per case, (callback, the n messages)."""
    import numpy as np
    from rclpy.parameter import Parameter
    from rclpy.serialization import serialize_message

    from admire_sim_ros.flight_tags import TopicTagger
    from admire_sim_ros.ros.actuators_node import ActuatorsNode
    from admire_sim_ros.ros.graph.messages import aero_state_msg, surface_commands_msg, to_time
    from admire_sim_ros.ros.plant_node import PlantNode
    from admire_sim_ros.ros.sensors_node import SensorsNode
    from pftc_interfaces.msg import SurfaceStages
    from pftc_ros.ros.controller_node import ControllerNode
    overrides = ([Parameter('key_file', value=key_file)] if auth == 'tagged' else
                 [Parameter('allow_unauthenticated', value=True)])
    # each set in a namespace of its own (one node name each)
    nodes = {name: cls(namespace=f'/{auth}', parameter_overrides=overrides) for name, cls in
             (('plant', PlantNode), ('actuators', ActuatorsNode), ('sensors', SensorsNode),
              ('controller', ControllerNode))}
    plant = nodes['plant']
    plant.waiting = False                       # no listeners to wait for: start at once
    nodes['actuators'].peers_stages = nodes['controller'].peers = lambda: True
    # a controller following the flight has dropped its surface_positions subscription (its
    # first position after it answered), and the plant publishes positions only while anybody
    # subscribes: as in flight, none go out (the actuators drop theirs at their first command)
    controller = nodes['controller']
    controller.destroy_subscription(controller.sub_positions)
    controller.sub_positions = None
    period = 0.01
    key = None
    if auth == 'tagged':
        from admire_sim_ros.fault_auth import load_key
        key = load_key(key_file)

    def sealed(inbox, raws):
        """The messages as their publisher sends them: tagged with the run's key for the
        topic of the node's `inbox`."""
        if key is None:
            return raws
        tagger = TopicTagger(key, inbox.topic)
        return [tagger.seal_cdr(k, raw) for k, raw in enumerate(raws)]

    def stages_msg(k):
        m = SurfaceStages()
        m.header.stamp = to_time(k * period)
        m.period, m.substeps = period, plant.substeps
        m.stage_effective = [0.0] * (plant.substeps * 24)
        return serialize_message(m)
    states = [serialize_message(aero_state_msg(np.zeros(5), plant.plant.alpha_trim, k * period))
              for k in range(n)]
    commands = [serialize_message(surface_commands_msg(np.zeros(6), np.zeros(2), k * period))
                for k in range(n)]
    a, s, c = nodes['actuators'], nodes['sensors'], nodes['controller']
    inputs = {'plant': (plant.on_stages, sealed(plant.in_stages,
                                                [stages_msg(k) for k in range(n)])),
              'actuators': (a.on_command, sealed(a.in_commands, commands)),
              'sensors': (s.on_state, sealed(s.inbox, states)),
              'controller': (c.on_measurement, sealed(c.in_measured, states))}
    return nodes, inputs


def timed(callback, chunk):
    """(CPU us, wall us) per call of callback over chunk."""
    c0, t0 = time.process_time(), time.perf_counter()
    for m in chunk:
        callback(m)
    c1, t1 = time.process_time(), time.perf_counter()
    return (c1 - c0) / len(chunk) * 1e6, (t1 - t0) / len(chunk) * 1e6


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--periods', type=int, default=2000)
    parser.add_argument('--repeats', type=int, default=5)
    parser.add_argument('--auth', choices=('both', 'tagged', 'untagged'), default='both')
    parser.add_argument('--profile', choices=[name for name, _ in CASES],
                        help='profile this callback too (cProfile, top 25 by own time)')
    args = parser.parse_args()
    import subprocess  # the nodes are imported from the installed packages: bring them up to date
    subprocess.run(['bash', str(ROOT / 'scripts' / 'bootstrap.sh')], check=True,
                   stdout=subprocess.DEVNULL)
    os.environ.update(ros_env('/tmp/pftc-callback-bench-log'))
    os.chdir(ROOT)
    import rclpy

    from admire_sim_ros.fault_auth import write_key
    modes = ('tagged', 'untagged') if args.auth == 'both' else (args.auth,)
    n = args.periods * (args.repeats + (args.profile is not None))
    with tempfile.NamedTemporaryFile('w', suffix='.yaml') as f, \
            tempfile.TemporaryDirectory() as keys:
        f.write(ALONE)
        f.flush()
        key_file = str(Path(keys) / 'fault.key')            # the run's key, as launch.sh's
        write_key(key_file)
        rclpy.init(args=['bench', '--ros-args', '--params-file', 'config/ros/graph.yaml',
                         '--params-file', f.name])
        built = {mode: build(mode, key_file, n) for mode in modes}
    best = {(mode, name): (float('inf'), float('inf')) for mode in modes for name, _ in CASES}
    for r in range(args.repeats):               # the modes take turns
        for mode in modes:
            for name, _ in CASES:
                callback, msgs = built[mode][1][name]
                cpu, wall = timed(callback, msgs[r * args.periods:(r + 1) * args.periods])
                b = best[(mode, name)]
                best[(mode, name)] = (min(b[0], cpu), min(b[1], wall))
    print(f'per control period, best of {args.repeats} x {args.periods} calls; load average '
          f'{os.getloadavg()[0]:.1f}\n')
    print('| callback | ' + ' | '.join(f'{m} CPU us | {m} wall us' for m in modes) + ' |')
    print('|---|' + '---|---|' * len(modes))
    for name, what in CASES + (('all four', ''),):
        cells = []
        for mode in modes:
            if name == 'all four':
                cpu = sum(best[(mode, c)][0] for c, _ in CASES)
                wall = sum(best[(mode, c)][1] for c, _ in CASES)
            else:
                cpu, wall = best[(mode, name)]
            cells += [f'{cpu:.0f}', f'{wall:.0f}']
        print(f'| {name}{f" ({what})" if what else ""} | ' + ' | '.join(cells) + ' |')
    if args.profile:
        import cProfile
        import pstats
        mode = modes[0]
        callback, msgs = built[mode][1][args.profile]
        chunk = msgs[args.repeats * args.periods:]
        profiler = cProfile.Profile()
        profiler.enable()
        for m in chunk:
            callback(m)
        profiler.disable()
        print(f'\n{args.profile} ({mode}), {len(chunk)} calls under cProfile:')
        pstats.Stats(profiler).sort_stats('tottime').print_stats(25)
    for mode in modes:
        nodes = built[mode][0]
        done = {'plant': nodes['plant'].k, 'actuators': nodes['actuators'].last_k + 1,
                'controller': nodes['controller'].last_k + 1}
        for name, k in done.items():
            if k != args.periods * args.repeats + (args.periods if (mode, name) == (
                    modes[0], args.profile) else 0):
                print(f'({mode} {name} handled {k} of {n} periods: its timing is not of full '
                      f'periods)')
        for node in nodes.values():
            node.destroy_node()
    rclpy.try_shutdown()


if __name__ == '__main__':
    main()
