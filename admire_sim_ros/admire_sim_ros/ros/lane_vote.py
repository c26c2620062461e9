"""The actuators' vote among the lanes (launch.sh --lanes N > 1): each lane's sensors and
controller send their command on `lane<i>/surface_commands`, and the actuators follow, per
surface and period, what voting.Voter selects.

When a period is voted. The vote of period k waits for the lanes it expects - those that
answered the previous period, in the vote or out of it (so that a recovered lane can show it
agrees and rejoin); when none did (the first period, or every lane silent), those in the vote -
and goes when all of them are in, or when `lane_deadline` s of wall time have passed since the
first lane's command of the period (a lane that never answers cannot stall the loop). A lane
that missed the period before is not waited for: its command is voted if it comes before the
vote, else it counts as late and the next vote waits for it again. A lane that falls silent so
costs one deadline, in the period it fell silent, not one per period until the vote takes it
out P periods later: in realtime a vote at the deadline leaves little of the period for the
stages, and P such votes in a row would fly periods on held stages.

In lockstep the deadline is 1.0 s: simulated time waits, so it costs only wall time; it is long
beside a lane's answer (the in-process cycle of four nodes takes about 1.4 ms here, separate
processes a few ms), so a healthy lane on a busy machine is not taken for a silent one. In
realtime 3 ms: the plant steps on the wall clock every 10 ms, and stages later than that fly
the period on the stages before; a deadline is seen at the timer, every half deadline, so a
vote by deadline goes at most 4.5 ms after the first lane's command, which with the lanes' way
up and the stages' way down (a few ms on a quiet machine) stays within the period: at 5 ms the
period a killed lane first missed flew on held stages in 6 of 10 runs, at 3 ms in none, and a
healthy lane came after the deadline in 0 or 1 of 1,400 periods (docs/node_graph.md, "Lanes",
has the measured parts). A command of a later period
than one waiting votes the waiting one at once (realtime: its lanes are late).

An injected silent fault drops the lane's commands where they are received. In realtime that
is a lane gone silent (the vote waits its deadline); in lockstep a silenced command still
answers its period, with nothing, so that a period whose every lane is silenced is voted at
once (no command selected: the surfaces hold) instead of waiting for a first command that
never comes, simulated time standing still at the fault's start.

A lane's command that comes after its period was voted is counted as late (`late`, per lane)
and is not voted; the stages of that period say 'missing' for it (lane_check 1). A repeat of
the last voted period by any lane is answered with the same stages (topics.Answers). With no
command selected (no lane left, or none answered) the surfaces hold the last command, as the
actuators' watchdog does.

Every vote-out, latch (a lane's lane_latch-th vote-out: out for the flight, voting.Voter) and
rejoin is logged, reported on /diagnostics (WARN / OK, '<actuators> lanes') and counted in
`events`; each period's lane status goes in the stages' lane block (lanes in
the vote, each lane's check), which the plant passes into the telemetry the recorder keeps
and the viz bridge draws.
"""
from __future__ import annotations

import time

from admire_sim_ros.voting import (
    LATCHED,
    MISSING,
    NON_FINITE,
    OK,
    OUT_OF_TOLERANCE,
    LaneFaults,
    Voter,
)

CHECK_CODES = {OK: 0, MISSING: 1, NON_FINITE: 2, OUT_OF_TOLERANCE: 3}
DEADLINES = {'lockstep': 1.0, 'realtime': 0.003}      # s, lane_deadline 0


class LaneVote:
    """The lanes' subscriptions, the commands of the periods not voted yet, and the vote."""

    def __init__(self, node, msg_type, qos):
        from functools import partial

        from rclpy.clock import Clock, ClockType
        self.node, self.n = node, node.config.lanes
        self.deadline = node.config.lane_deadline or DEADLINES[node.config.mode]
        self.voter = Voter(self.n, latch=node.config.lane_latch)
        self.inboxes = []
        for i in range(self.n):
            sub = node.create_subscription(msg_type, f'lane{i + 1}/surface_commands',
                                           partial(self.on_command, i), qos, raw=True)
            self.inboxes.append(node.auth.inbox(sub.topic_name))
        self.pending = {}            # period -> [wall s of the first command, commands, refs]
        self.voted = -1              # the last period voted
        self.answered = set()        # lanes that answered the last voted period
        self.by_deadline = 0         # votes that went at the deadline, a lane not in
        self.missing_at_vote = set()
        self.late = [0] * self.n     # commands that came after their period's vote
        self.events = []             # (period, 'out' | 'latched' | 'rejoin', lane (1-based), reason)
        self.faults = [LaneFaults() for _ in range(self.n)]   # injected lane faults
        self.spread = []             # wall s from a period's first lane to its last (all in)
        node.create_timer(min(self.deadline / 2, 0.05), self.on_timer,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))

    def on_command(self, i, raw):
        node = self.node
        taken = node.decode_command(raw, self.inboxes[i])
        if taken is None:
            return
        k, command, reference = taken
        # an injected lane fault acts here, where the lane's command is received (it models
        # the lane's computer or its link; the lane itself runs on unchanged), on every command
        # of its lane: a silent lane's command that comes after its period's vote is no sign
        # of life either (taken for one, the next vote would wait its deadline for the lane)
        command = self.faults[i].apply(command, k * node.period, k)
        silenced = command is None
        if silenced and (node.config.mode != 'lockstep' or k <= self.voted):
            return                              # silent: as if nothing had come
        # lockstep: a silenced command still tells the vote that its lane answered the period,
        # with nothing (missing): simulated time waits for the vote, and with every lane
        # silenced no command would start the deadline, the flight standing still at the
        # fault's start for good; the vote's outcome is the one the deadline would give
        if k <= self.voted:
            if k == self.voted and i not in self.missing_at_vote:
                node.answers.repeat(k)          # the same stages again
                return
            if k == self.voted and i in self.missing_at_vote:
                self.missing_at_vote.discard(i)
                self.answered.add(i)            # alive: the next vote waits for it
                self.late[i] += 1
                node.get_logger().warning(f'lane {i + 1}: its command of period {k} came after '
                                          f'the vote ({self.late[i]} late so far)',
                                          throttle_duration_sec=1.0)
            return
        if node.answers.reach.beyond(k):
            return                              # logged by the node's Reach elsewhere
        if not node.ready(k):
            return
        for older in sorted(p for p in self.pending if p < k):
            self.vote(older)
        entry = self.pending.setdefault(k, [time.monotonic(), [None] * self.n,
                                            [None] * self.n, set()])
        entry[1][i], entry[2][i] = command, reference
        entry[3].add(i)                         # the lanes that answered (silenced or not)
        if all(j in entry[3] for j in self.expected()):
            if all(c is not None for c in entry[1]) and len(self.spread) < 100_000:
                self.spread.append(time.monotonic() - entry[0])
            self.vote(k)

    def summary(self) -> str:
        """The lanes' arrival spread (first to last command of a period, all lanes in: what
        the deadline must cover), the late commands, the vote-outs and the lanes latched out,
        for the log."""
        import numpy as np
        text = f'{len(self.events)} vote-out/latch/rejoin event(s)'
        latched = [f'lane {j + 1}' for j, s in enumerate(self.voter.states) if s.latched]
        if latched:
            text += f' ({", ".join(latched)} latched out)'
        text += f'; late commands per lane {self.late}; votes at the deadline {self.by_deadline}'
        if self.spread:
            ms = np.array(self.spread) * 1e3
            text += (f'; lanes\' arrival spread over {len(ms)} periods: median '
                     f'{np.median(ms):.3f} ms, p99 {np.percentile(ms, 99):.3f} ms, max '
                     f'{ms.max():.3f} ms (deadline {self.deadline * 1e3:g} ms)')
        return text

    def set_faults(self, faults):
        """The lanes' faults from the injector's list (voting.lane_faults_of), in force from
        the next command on."""
        self.faults = list(faults)
        held = sum(len(f.faults) for f in self.faults)
        if held:
            self.node.get_logger().info(f'{held} lane fault(s) from the injector in force')

    def expected(self):
        """The lanes a vote waits for: those that answered the period voted last; when none
        did (the first period, or every lane silent), those in the vote."""
        if self.answered:
            return sorted(self.answered)
        return list(self.voter.lanes_in)

    def on_timer(self):
        now = time.monotonic()
        for k in sorted(self.pending):
            if now - self.pending[k][0] >= self.deadline:
                self.by_deadline += 1
                self.vote(k)

    def vote(self, k):
        node = self.node
        _, commands, refs, _ = self.pending.pop(k)
        v = self.voter.vote(commands, k)
        self.voted = k
        self.answered = {j for j in range(self.n) if commands[j] is not None}
        self.missing_at_vote = set(range(self.n)) - self.answered
        for event in v.events:
            lane = event[1] + 1
            if event[0] == 'out':
                why = ('latched, and a lane rejoined' if event[2] == LATCHED else
                       f'{event[2]} for {self.voter.periods} periods')
                text = f'lane {lane} voted out at period {k} ({why})'
                node.get_logger().warning(text)
                node.report(1, text)
                self.events.append((k, 'out', lane, event[2]))
            elif event[0] == 'latched':
                text = (f'lane {lane} latched out at period {k}: voted out '
                        f'{self.voter.states[event[1]].outs} times in the flight (lane_latch '
                        f'{self.voter.latch}); it comes back only if no lane is left in the vote')
                node.get_logger().warning(text)
                node.report(1, text)
                self.events.append((k, 'latched', lane, ''))
            else:
                text = f'lane {lane} rejoined the vote at period {k}'
                node.get_logger().info(text)
                node.report(0, text)
                self.events.append((k, 'rejoin', lane, ''))
        pad = (0,) * (3 - self.n)
        node.lane_block = (self.n, tuple(int(x) for x in v.lanes_in) + pad,
                           tuple(CHECK_CODES[c] for c in v.checks) + pad, 0)
        if v.command is None:
            command, reference = node.last_command, node.last_reference
        else:
            command = v.command
            reference = refs[v.used[0]] if refs[v.used[0]] is not None else node.last_reference
        node.follow(k, command, reference)
