"""The priority of the processes that share the machine with a flight and have no deadline.

A realtime loop on two cores flies periods on held stages when an operator's fault-inject
starts up beside it at the default priority (Python's imports, rclpy, discovery: a second or
two of CPU; docs/node_graph.md). So those processes lower their priority by BACKGROUND_NICE:
launch.sh starts the listeners and the fault injector with `nice -n 10` in realtime, and
fault-inject and pftc-reference, run as programs, call yield_to_the_loop first (stdlib only
here, so that it runs before their heavier imports).
"""
import os

#: how much such a process lowers its priority (a nice increment; lowering needs no privilege)
BACKGROUND_NICE = 10


def yield_to_the_loop():
    """Lower this process's priority by BACKGROUND_NICE (os.nice), so that the loop of a flight
    on the same machine gets the CPU first. A system that refuses (OSError) leaves it as it
    is."""
    try:
        os.nice(BACKGROUND_NICE)
    except OSError:
        pass
