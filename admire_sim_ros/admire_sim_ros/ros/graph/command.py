"""What the operator's commands (fault-inject, pftc-reference) share: the run's key, rclpy
without its own signal handler, and Ctrl-C as one line."""
from __future__ import annotations

import sys

from admire_sim_ros.fault_auth import KeyFileError, find_key


def init_rclpy():
    """rclpy.init for a command: Ctrl-C raises KeyboardInterrupt wherever it comes (rclpy's
    own handler would shut the context down under a waiting call, which then fails with an
    RCLError and a traceback)."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)


def send_signed(prog: str, args, send, interrupted: str) -> int:
    """The exit status of `send(key)`, the key the run's (`args.key_file`, or found as
    fault_auth.find_key finds it), None with `args.unauthenticated`: 2 and one line when no
    key is found; 130 and one line ('<prog>: interrupted before <interrupted>') when Ctrl-C
    comes before send is done."""
    key = None
    if not args.unauthenticated:
        try:
            key, _ = find_key(args.key_file)
        except KeyFileError as exc:
            print(f'{prog}: {exc}', file=sys.stderr)
            return 2
    try:
        return send(key)
    except KeyboardInterrupt:
        print(f'{prog}: interrupted before {interrupted}', file=sys.stderr)
        return 130
