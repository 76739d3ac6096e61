"""
Benchmark 3: guidance node latency, sustained rate and memory, against a bare echo node.

Two processes run side by side on the same DDS (loopback): the real ``guidance_node``
(coupled mode, following a path, so every odometry does the full work: validation,
path manager, LOS law, the desired attitude; track errors, LOS point and markers are
published only to listeners, and nobody listens here) and ``bench/echo_node.py``
(same QoS, answers each odometry with an empty QuaternionStamped), plus the same echo with
every other entity of the guidance node's interface idle beside it (``--interface``: the
waypoints subscription, two services, one timer, four publishers), which tells the
executor's cost of the interface from the cost of the guidance work. A measuring node in
this process sends Odometry with a unique stamp and times the answer that carries it.

- Latency: ping-pong round trips (one message in flight), in interleaved blocks
  (guidance, echo, echo, guidance, ...): p50, p90, p99, max and the ratios to the echo.
- Node CPU per message (psutil user+sys of the node process over a windowed stream).
- Sustained rate: guidance and echo climb a ladder of odometry rates together (125 Hz to
  8 kHz in 19 % steps, 2 s each, answers counted against messages sent), then each one
  climbs on from its last passed rung in 4.4 % steps up to the rung it failed (a 19 %
  step cannot resolve a 0.9 ratio): each one's highest rate with no dropped answer, and
  their ratio (issue 13, item 5: >= 0.9). The measurer's achieved send rate is reported
  too: above it the sender, not the node, is the limit.
- Where the time goes at the limit: with py-spy (full size), a windowed stream to each
  node is sampled and its main thread's busy time split by activity (``profiling.py``),
  scaled by its CPU per message.
- Memory: RSS of the guidance node after 1,000 and after 100,000 messages.

The round trips of both nodes are kept (``latency_samples_us``) for the latency plot
(``plots.py``).
"""

import gc
import statistics
import sys
import time
from typing import Any, Dict, List, Optional, Sequence

import common
import profiling
import ros_harness as harness

NAME = 'node'
GUIDANCE_NS = '/bench_node/guidance'
ECHO_NS = '/bench_node/echo'
ECHO_IFACE_NS = '/bench_node/echo_interface'
GUIDANCE_PARAMS = {'mode': 'coupled', 'lookahead_horizontal': 8.0,
                   'lookahead_vertical': 6.0, 'acceptance_radius': 3.0}


def wait_following(m: harness.Measurer, name: str, timeout: float = 20.0) -> bool:
    """Ping ``name`` until it answers (the path was accepted and it is following)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if m.ping(name, timeout=0.2) is not None:
            return True
    return False


def set_path(m: harness.Measurer, name: str, namespace: str,
             waypoints: Sequence[Sequence[float]], wait: float = 5.0,
             attempts: int = 6) -> bool:
    """
    Publish the path until the node answers odometry (at most ``attempts`` times).

    A reliable, volatile, depth-1 sample published just after the publisher sees the
    subscription can still be lost while the subscriber side completes discovery (as
    with ``ros2 topic pub --once``), so the path is sent again when no answer comes.
    """
    for _ in range(attempts):
        m.publish_path(namespace, waypoints)
        if wait_following(m, name, timeout=wait):
            return True
    return False


def latency_blocks(m: harness.Measurer, names: Sequence[str], samples: int, block: int
                   ) -> Dict[str, Dict[str, Any]]:
    """
    Interleaved ping-pong blocks, the order reversed every round (ABBA...).

    Returns per target the round trips (µs), the losses and each block's median, so that
    ratios can also be taken block by block (neighbouring blocks share the machine's
    state of the moment).
    """
    rtts = {name: [] for name in names}
    medians = {name: [] for name in names}
    lost = dict.fromkeys(names, 0)
    order = list(names)
    gc_was_enabled = gc.isenabled()
    gc.disable()                  # no collector pause in the measurer mid-block
    try:
        while min(len(v) + lost[k] for k, v in rtts.items()) < samples:
            for name in order:
                values = []
                for _ in range(block):
                    rtt = m.ping(name)
                    if rtt is None:
                        lost[name] += 1
                    else:
                        values.append(rtt)
                rtts[name] += values
                if values:
                    medians[name].append(statistics.median(values))
            order.reverse()
            m.clear()
            gc.collect()
    finally:
        if gc_was_enabled:
            gc.enable()
    return {name: {'rtt_us': rtts[name][:samples], 'lost': lost[name],
                   'block_medians_us': medians[name]} for name in names}


def paired_block_ratio(lat: Dict[str, Dict[str, Any]], a: str, b: str) -> Dict[str, float]:
    """Summarise the ratios of block medians of ``a`` and ``b`` taken in the same round."""
    return common.summary([common.ratio(x, y) for x, y in
                           zip(lat[a]['block_medians_us'], lat[b]['block_medians_us'])])


def stream(m: harness.Measurer, name: str, count: int, window: int = 8,
           checkpoints: Sequence[int] = (), proc: Any = None) -> Dict[str, Any]:
    """
    Send ``count`` odometry messages to ``name`` with at most ``window`` unanswered.

    Flow control keeps the node's 10-deep odometry queue from overflowing, so this is
    the node's own throughput. Returns the rate, losses, the node's CPU per message and
    its RSS at each checkpoint (number of messages answered).
    """
    import psutil
    ps = psutil.Process(proc.pid) if proc is not None else None
    cpu0 = sum(ps.cpu_times()[:2]) if ps else None
    base = m.answers[name]
    sent = lost = 0
    rss = {}
    pending = sorted(checkpoints)
    last_progress = time.monotonic()
    last_answered = 0
    t0 = time.perf_counter()
    while True:
        answered = m.answers[name] - base
        while pending and answered >= pending[0]:
            rss[pending.pop(0)] = harness.rss_bytes(proc) if proc is not None else None
        if answered >= count:
            break
        if answered != last_answered:
            last_answered = answered
            last_progress = time.monotonic()
        outstanding = sent - answered - lost
        if outstanding < window:
            m.send(name)
            sent += 1
            if sent % 5000 == 0:
                m.clear()
            m.spin_once(0.0)
        else:
            m.spin_once(0.05)
            if time.monotonic() - last_progress > 0.5:       # answers lost: reopen window
                lost += outstanding
                last_progress = time.monotonic()
    elapsed = time.perf_counter() - t0
    cpu = (sum(ps.cpu_times()[:2]) - cpu0) if ps else None
    m.clear()
    return {'messages': count, 'sent': sent, 'lost': lost, 'seconds': elapsed,
            'answers_per_s': count / elapsed,
            'node_cpu_us_per_msg': None if cpu is None else cpu / count * 1e6,
            'rss_bytes_at': rss}


#: Missed send slots the rate sender makes up for at once (below names.QOS_ODOM's depth
#: of 10): a loaded 2-core machine wakes a sleeping sender milliseconds late.
CATCH_UP = 8


def rate_run(m: harness.Measurer, name: str, rate: float, duration: float,
             grace: float = 0.5) -> Dict[str, Any]:
    """
    Send odometry at a steady ``rate`` Hz for ``duration`` s; count the answers.

    The sender sleeps until each send time and takes the answers straight from the
    subscription between sends (little CPU of the two cores). When the OS wakes it late it
    catches up, sending the missed slots back to back, up to ``CATCH_UP`` of them (fewer
    than the odometry queue's depth, so a node that keeps up on average drops nothing);
    later than that it skips the missed slots (a slip). Its achieved rate is reported; the
    measurer's collector is off during the run.
    """
    period = int(1e9 / rate)
    n = max(1, int(rate * duration))
    base = m.answers[name]
    clock = time.perf_counter_ns
    sleep = time.sleep
    slips = 0
    gc_was_enabled = gc.isenabled()
    gc.disable()
    try:
        t_next = t0 = clock()
        for _ in range(n):
            m.drain(name)
            now = clock()
            if now - t_next > CATCH_UP * period:
                slips += 1
                t_next = now
            elif t_next > now:
                sleep((t_next - now) * 1e-9)
            m.send(name)
            t_next += period
        send_seconds = (clock() - t0) * 1e-9
        end = time.monotonic() + grace
        while time.monotonic() < end:
            m.drain(name)
            sleep(0.005)
    finally:
        if gc_was_enabled:
            gc.enable()
    received = m.answers[name] - base
    m.clear()
    achieved = n / send_seconds if send_seconds > 0 else float('inf')
    return {'rate_hz': rate, 'sent': n, 'answered': received, 'dropped': n - received,
            'achieved_send_rate_hz': achieved, 'sender_slips': slips,
            'sender_kept_up': achieved >= 0.95 * rate}


#: The rate ladder, Hz: 2^(1/4) steps (19 %) from 125 Hz to 8 kHz (a loaded 2-core
#: machine may not send 500 Hz steadily: the ladder must start below that).
RATE_LADDER = [round(125.0 * 2.0 ** (k / 4.0)) for k in range(25)]
#: The fine steps between a passed rung and the next one: 2^(1/16) (4.4 %).
FINE_STEPS = 4


def _climb(m: harness.Measurer, rungs: Dict[str, List[float]], duration: float,
           attempts: int, runs: Dict[str, List[Dict[str, Any]]],
           best: Dict[str, Optional[float]], stopped_by: Dict[str, Optional[str]]) -> None:
    """
    Climb each target's own rungs together, one rung of each per step (rate_ladder).

    Updates ``runs``, ``best`` and ``stopped_by`` in place; a target whose rungs run out
    keeps ``stopped_by`` as it was.
    """
    climbing = [name for name in rungs if rungs[name]]
    i = 0
    while climbing:
        for name in (list(climbing) if i % 2 == 0 else climbing[::-1]):
            rate = rungs[name][i]
            for _ in range(attempts):
                run = rate_run(m, name, rate, duration)
                runs[name].append(run)
                if run['dropped'] == 0 or not run['sender_kept_up']:
                    break
            if run['sender_kept_up'] and run['dropped'] == 0:
                best[name] = rate
                if i + 1 == len(rungs[name]):
                    climbing.remove(name)
            else:
                stopped_by[name] = 'sender' if not run['sender_kept_up'] else 'dropped'
                climbing.remove(name)
        i += 1


def rate_ladder(m: harness.Measurer, names: Sequence[str], rates: Sequence[float],
                duration: float, attempts: int = 2, fine_steps: int = 0) -> Dict[str, Any]:
    """
    Find each target's highest odometry rate with no dropped answer, in one run.

    The targets climb the ladder together (at each rate each one still climbing runs
    once, the order alternating), so they see the machine in the same state. A rate is
    passed when one of ``attempts`` runs has no dropped answer (a second run only after
    a failure: a scheduling hiccup of the shared machine is not the node's limit); a
    target stops at its first failed rate. When the sender could not keep the rate, the
    target stops too, limited by the sender. With ``fine_steps`` > 1, each target that
    dropped answers then climbs again, together, from its last passed rate toward the
    rate it failed in ``fine_steps`` equal ratio steps (the last of which is that rate).
    """
    runs: Dict[str, List[Dict[str, Any]]] = {name: [] for name in names}
    best: Dict[str, Optional[float]] = dict.fromkeys(names)
    stopped_by: Dict[str, Optional[str]] = dict.fromkeys(names)
    _climb(m, {name: list(rates) for name in names}, duration, attempts, runs, best,
           stopped_by)
    for name in names:
        if stopped_by[name] is None:
            stopped_by[name] = 'top of the ladder'
    fine: Dict[str, List[float]] = {}
    for name in names:
        k = rates.index(best[name]) if best[name] in rates else -1
        if fine_steps > 1 and stopped_by[name] == 'dropped' and 0 <= k < len(rates) - 1:
            step = (rates[k + 1] / rates[k]) ** (1.0 / fine_steps)
            fine[name] = [round(rates[k] * step ** j) for j in range(1, fine_steps)]
    _climb(m, fine, duration, attempts, runs, best, stopped_by)
    return {'runs': runs, 'max_sustained_rate_hz': best, 'stopped_by': stopped_by}


def run(quick: bool = False, results_dir: Optional[str] = None,
        source: bool = False) -> Dict[str, Any]:
    """Run benchmark 3, print its table, write ``node.json``; return the result."""
    if quick:
        samples, block, rates, duration, attempts = 40, 10, [200.0, 400.0], 0.3, 1
        mem_points, echo_stream = (50, 300), 200
    else:
        samples, block, rates, duration, attempts = 3000, 50, RATE_LADDER, 2.0, 2
        mem_points, echo_stream = (1_000, 100_000), 20_000
    procs = []
    m = None
    try:
        guidance = harness.spawn_guidance(GUIDANCE_NS, GUIDANCE_PARAMS, source=source)
        procs.append(guidance)
        echo = harness.spawn_echo(ECHO_NS)
        procs.append(echo)
        procs.append(harness.spawn_echo(ECHO_IFACE_NS, 'interface'))
        m = harness.Measurer({'guidance': GUIDANCE_NS, 'echo': ECHO_NS,
                              'echo_interface': ECHO_IFACE_NS})
        if not m.wait_matched():
            raise RuntimeError('nodes did not come up:\n' + harness.read_log(guidance)
                               + harness.read_log(echo))
        waypoints = harness.path_waypoints(10)
        m.track = harness.segment_track(waypoints[0], waypoints[1])
        if not set_path(m, 'guidance', GUIDANCE_NS, waypoints):
            raise RuntimeError('guidance node never answered:\n' + harness.read_log(guidance))
        targets_order = ('guidance', 'echo', 'echo_interface')
        latency_blocks(m, targets_order, min(200, samples), min(block, 100))  # warm-up
        lat = latency_blocks(m, targets_order, samples, block)
        stats = {name: common.latency_summary(v['rtt_us']) for name, v in lat.items()}
        ratios = {k: common.ratio(stats['guidance'][k], stats['echo'][k])
                  for k in ('p50', 'p90', 'p99', 'max', 'mean')}
        ratios_iface = {k: common.ratio(stats['guidance'][k], stats['echo_interface'][k])
                        for k in ('p50', 'p90', 'p99', 'max', 'mean')}
        block_ratio = paired_block_ratio(lat, 'guidance', 'echo')
        ladder = rate_ladder(m, ('echo', 'guidance'), rates, duration, attempts,
                             0 if quick else FINE_STEPS)
        rate_runs = ladder['runs']
        sustained = ladder['max_sustained_rate_hz']
        echo_cost = stream(m, 'echo', echo_stream, proc=echo)
        mem = stream(m, 'guidance', mem_points[-1], checkpoints=mem_points, proc=guidance)
        rss_first = mem['rss_bytes_at'].get(mem_points[0])
        rss_last = mem['rss_bytes_at'].get(mem_points[-1])
        memory = {'after_messages': mem_points, 'rss_bytes': [rss_first, rss_last],
                  'growth_bytes': (rss_last - rss_first) if rss_first and rss_last else None,
                  'ratio': common.ratio(rss_last, rss_first) if rss_first else None,
                  'echo_rss_bytes': harness.rss_bytes(echo)}
        profiles = {}
        if not quick and profiling.py_spy():
            profiles = profile_streams(m, {'guidance': guidance, 'echo': echo}, 5000)
        alive = {'guidance': guidance.poll() is None, 'echo': echo.poll() is None}
    finally:
        if m is not None:
            m.close()
        for proc in procs:
            harness.stop(proc)
    rate_ratio = common.ratio(sustained['guidance'], sustained['echo'])
    cpu = {'guidance': mem['node_cpu_us_per_msg'], 'echo': echo_cost['node_cpu_us_per_msg']}
    figures = [
        common.figure('rtt_p50_over_echo', 'node: round trip p50, guidance_node',
                      stats['guidance']['p50'], 'µs', stats['echo']['p50'], 'bare echo node'),
        common.figure('rtt_p99_over_echo', 'node: round trip p99, guidance_node',
                      stats['guidance']['p99'], 'µs', stats['echo']['p99'], 'bare echo node'),
        common.figure('rate_over_echo', 'node: highest odometry rate with no dropped answer',
                      sustained['guidance'], 'Hz', sustained['echo'], 'bare echo node'),
        common.figure('cpu_per_msg_over_echo', 'node: CPU per odometry message',
                      cpu['guidance'], 'µs', cpu['echo'], 'bare echo node'),
    ]
    targets = [
        common.target('node: round-trip p50 guidance / echo', ratios['p50'], 1.15, '<=',
                      'rtt_p50_over_echo'),
        common.target('node: round-trip p99 guidance / echo', ratios['p99'], 1.3, '<=',
                      'rtt_p99_over_echo'),
        common.target('node: highest odometry rate with no dropped answer, guidance / echo '
                      '(same run)', rate_ratio, 0.9, '>=', 'rate_over_echo'),
        common.target('node: highest odometry rate with no dropped output (Hz)',
                      sustained['guidance'] or 0.0, 1000.0, '>='),
    ]
    result = {
        'params': {'latency_samples': samples, 'block': block, 'rates_hz': rates,
                   'rate_duration_s': duration, 'memory_points': list(mem_points),
                   'guidance_params': GUIDANCE_PARAMS, 'path_waypoints': 10,
                   'node_executable': harness.guidance_command(source)[0], 'quick': quick},
        'latency_us': stats,
        'latency_lost': {name: v['lost'] for name, v in lat.items()},
        'latency_ratio_guidance_over_echo': ratios,
        'latency_ratio_guidance_over_echo_with_interface': ratios_iface,
        'latency_block_median_ratio': block_ratio,
        'excess_latency_us': {k: stats['guidance'][k] - stats['echo'][k]
                              for k in ('p50', 'p99')},
        'latency_samples_us': {name: v['rtt_us'] for name, v in lat.items()
                               if name in ('guidance', 'echo')},
        'rate_runs': rate_runs,
        'max_sustained_rate_hz': sustained,
        'rate_stopped_by': ladder['stopped_by'],
        'rate_ratio_guidance_over_echo': rate_ratio,
        'throughput_windowed': {'guidance': {k: v for k, v in mem.items()
                                             if k != 'rss_bytes_at'},
                                'echo': {k: v for k, v in echo_cost.items()
                                         if k != 'rss_bytes_at'}},
        'node_cpu_us_per_msg': cpu,
        'profile_at_rate_limit': profiles,
        'cost_split_us_per_msg': {name: profiling.split_us(p, main_us)
                                  for name, (p, main_us) in profiles.items()},
        'memory': memory,
        'processes_alive_at_end': alive,
        'figures': figures,
        'targets': targets,
    }
    path = common.write_result(NAME, result, results_dir)
    rows = []
    for k in ('p50', 'p90', 'p99', 'max'):
        rows.append((f'round trip {k}', stats['guidance'][k], stats['echo'][k],
                     ratios[k], f'µs (echo with the guidance interface: '
                     f'{stats["echo_interface"][k]:.0f}, ratio {ratios_iface[k]:.3g})'))
    rows.append(('round trip, block-median ratio (median, IQR)', '', '',
                 f'{block_ratio["median"]:.3g} ({block_ratio["p25"]:.3g}–'
                 f'{block_ratio["p75"]:.3g})', ''))
    rows.append(('lost answers (latency)', lat['guidance']['lost'], lat['echo']['lost'],
                 '', 'msgs'))
    rows.append(('node CPU per message', mem['node_cpu_us_per_msg'],
                 echo_cost['node_cpu_us_per_msg'],
                 common.ratio(mem['node_cpu_us_per_msg'] or 0.0,
                              echo_cost['node_cpu_us_per_msg'] or 0.0), 'µs'))
    rows.append(('windowed throughput', mem['answers_per_s'], echo_cost['answers_per_s'],
                 common.ratio(mem['answers_per_s'], echo_cost['answers_per_s']), 'msg/s'))
    for name in ('guidance', 'echo'):
        rows.append((f'rate ladder, {name}: dropped at Hz', '', '', '', ', '.join(
            f'{r["rate_hz"]:.0f}:{r["dropped"]}' + ('' if r['sender_kept_up'] else '(sender)')
            for r in rate_runs[name])))
    rows.append(('max sustained rate', sustained['guidance'], sustained['echo'], rate_ratio,
                 f'Hz (stopped by: {ladder["stopped_by"]["guidance"]} / '
                 f'{ladder["stopped_by"]["echo"]})'))
    rows.append((f'RSS after {mem_points[0]:,} / {mem_points[-1]:,} msgs',
                 f'{(rss_first or 0) / 2**20:.1f} / {(rss_last or 0) / 2**20:.1f}',
                 f'{(memory["echo_rss_bytes"] or 0) / 2**20:.1f}',
                 memory['ratio'], 'MiB'))
    common.print_table('3. Guidance node vs bare echo node (odometry -> desired_attitude, '
                       'real processes, loopback DDS)', rows,
                       ('measure', 'guidance', 'echo', 'ratio', 'unit'))
    split = result['cost_split_us_per_msg']
    if split:
        common.print_table(
            "   where a message's CPU goes at the rate limit (py-spy shares of the busy "
            'samples x CPU per message)',
            [(name, category, v['share_of_busy'], v['us']) for name, table in split.items()
             for category, v in table.items() if v['share_of_busy'] >= 0.005],
            ('node', 'activity', 'share', 'µs/msg'))
    common.print_targets(targets)
    print(f'  -> {path}')
    result['path'] = path
    return result


def profile_streams(m: harness.Measurer, procs: Dict[str, Any], count: int
                    ) -> Dict[str, Any]:
    """
    Sample each node with py-spy during a windowed stream of ``count`` messages.

    Returns per node (the classified profile, the node's main-thread CPU µs per message
    in an unprofiled stream of the same size).
    """
    import tempfile
    out = {}
    with tempfile.TemporaryDirectory(prefix='bench-node-') as folder:
        for name, proc in procs.items():
            cpu0 = harness.thread_cpu_seconds(proc).get('main', 0.0)
            stream(m, name, count)
            main_us = (harness.thread_cpu_seconds(proc).get('main', 0.0) - cpu0) / count * 1e6
            spy = profiling.Spy(proc.pid, f'{folder}/{name}.txt')
            try:
                m.spin_for(1.0)                         # py-spy attached
                stream(m, name, count)
                out[name] = (spy.finish(), main_us)
            finally:
                spy.close()
    return out


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Command line: ``python bench/bench_node.py [--quick] [--source] [--results DIR]``."""
    return common.cli(run, __doc__, argv, nodes=True)


if __name__ == '__main__':
    sys.exit(main())
