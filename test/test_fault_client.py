"""A fault-injection client written from docs/node_graph.md alone ("A client of its own: the
request tag, byte for byte"), as a ROS user with another language would: the message, the
counter and the tag below follow that text, with Python's struct and hmac, and nothing of the
project's signing code (admire_sim_ros.fault_auth is not imported). It reproduces the
document's examples, and a fault-injector process accepts its requests."""
import hashlib
import hmac
import math
import os
import re
import secrets
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
VENV_BIN = Path(sys.executable).parent


# --- the client, from the document ------------------------------------------------------------

def u64(n: int) -> bytes:
    return struct.pack('<Q', n)


def u32(n: int) -> bytes:
    return struct.pack('<I', n)


def u8(flag: bool) -> bytes:
    return b'\x01' if flag else b'\x00'


def string(text: str) -> bytes:
    data = text.encode('utf-8')
    return u64(len(data)) + data


def floats(values) -> bytes:
    return u64(len(values)) + b''.join(struct.pack('<d', v) for v in values)


def inject_message(service, counter, actuators, type_, value, start_now, start_time, duration):
    return (string('pftc/inject_fault/1') + string(service) + u64(counter)
            + u64(len(actuators)) + b''.join(string(a) for a in actuators) + string(type_)
            + floats([value]) + u8(start_now) + floats([start_time, duration]))


def clear_message(service, counter, ids, all_):
    return (string('pftc/clear_faults/1') + string(service) + u64(counter) + u64(len(ids))
            + b''.join(u32(i) for i in ids) + u8(all_))


def read_key(path) -> bytes:
    return bytes.fromhex(Path(path).read_text().strip())


def sign(key: bytes, message: bytes) -> str:
    return hmac.new(key, message, hashlib.sha256).hexdigest()


# --- the document's examples ------------------------------------------------------------------

def _examples():
    text = (ROOT / 'docs' / 'node_graph.md').read_text()
    found = re.findall(r'is the (\d+) bytes\n\n((?: {6}[0-9a-f]+\n)+)\n +and its tag is '
                       r'`([0-9a-f]{64})`', text)
    assert len(found) == 2, 'the two examples of "A client of its own" in docs/node_graph.md'
    return [(int(n), bytes.fromhex(''.join(block.split())), tag) for n, block, tag in found]


def test_the_client_gives_the_documents_examples_byte_for_byte():
    key = bytes(range(32))
    (n1, inject, tag1), (n2, clear, tag2) = _examples()
    mine = inject_message('/uav1/inject_fault', 1700000000000000000, ['rc', 'lc'], 'outage',
                          0.0, False, 12.5, math.inf)
    assert len(mine) == n1 == 144 and mine == inject
    assert sign(key, mine) == tag1
    mine = clear_message('/uav1/clear_faults', 1700000000000000001, [5, 7], False)
    assert len(mine) == n2 == 78 and mine == clear
    assert sign(key, mine) == tag2


# --- a fault-injector process accepts the client's requests ---------------------------------

@pytest.fixture
def injector(tmp_path):
    """A fault-injector in the namespace /uav1 with a key file of this test's own making."""
    key_file = tmp_path / 'fault.key'
    fd = os.open(key_file, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, 'w') as f:
        f.write(secrets.token_hex(32) + '\n')
    env = dict(os.environ, ROS_LOG_DIR=str(tmp_path / 'ros-log'), PFTC_DIE_WITH_PARENT='1')
    env.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    proc = subprocess.Popen([str(VENV_BIN / 'fault-injector'), '--ros-args', '-r', '__ns:=/uav1',
                             '-p', f'key_file:={key_file}', '-p', 'claim_wait:=0.0',
                             '-p', f'audit_file:={tmp_path / "audit.log"}'],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    yield key_file, tmp_path / 'audit.log'
    proc.terminate()
    try:
        proc.wait(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def _call(executor, client, request):
    future = client.call_async(request)
    executor.spin_until_future_complete(future, timeout_sec=30.0)
    assert future.done(), 'no answer from the injector within 30 s'
    return future.result()


def test_requests_signed_by_the_client_are_accepted_by_the_injector(ctx, injector):
    import json

    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from pftc_interfaces.srv import ClearFaults, InjectFault
    key_file, audit = injector
    key = read_key(key_file)
    node = Node('client_of_its_own', context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    inject = node.create_client(InjectFault, '/uav1/inject_fault')
    clear = node.create_client(ClearFaults, '/uav1/clear_faults')
    assert inject.wait_for_service(timeout_sec=60.0) and clear.wait_for_service(timeout_sec=60.0)

    def inject_request(service='/uav1/inject_fault'):
        r = InjectFault.Request(actuators=['rc'], type='outage', value=0.0, start_now=False,
                                start_time=5.0, duration=math.inf, counter=time.time_ns())
        r.tag = sign(key, inject_message(service, r.counter, list(r.actuators), r.type,
                                         r.value, r.start_now, r.start_time, r.duration))
        return r
    request = inject_request()
    answer = _call(executor, inject, request)
    assert answer.success, answer.message
    assert len(answer.fault_ids) == 1
    # the same request again: its counter is used up
    again = _call(executor, inject, request)
    assert not again.success and again.message.startswith('counter:'), again.message
    # a tag over another aircraft's service name does not verify here
    other = _call(executor, inject, inject_request('/uav2/inject_fault'))
    assert not other.success and other.message.startswith('tag: wrong tag'), other.message
    # the clear request, by the same rules
    r = ClearFaults.Request(fault_ids=list(answer.fault_ids), all=False, counter=time.time_ns())
    r.tag = sign(key, clear_message('/uav1/clear_faults', r.counter, list(r.fault_ids), r.all))
    cleared = _call(executor, clear, r)
    assert cleared.success and cleared.cleared == 1, cleared.message
    lines = [json.loads(line) for line in audit.read_text().splitlines()]
    assert [line['outcome'] for line in lines] == ['accepted', 'refused', 'refused', 'accepted']
    executor.remove_node(node)
    node.destroy_node()
