"""
Benchmark 3: guidance node latency, sustained rate and memory, against a bare echo node.

Two processes run side by side on the same DDS (loopback): the real ``guidance_node``
(coupled mode, following a path, so every odometry does the full work: validation,
path manager, LOS law, three publications, markers at 5 Hz) and ``bench/echo_node.py``
(same QoS, answers each odometry with an empty QuaternionStamped), plus the same echo with
every other entity of the guidance node's interface idle beside it (``--interface``: the
waypoints subscription, two services, two timers, four publishers), which tells the
executor's cost of the interface from the cost of the guidance work. A measuring node in
this process sends Odometry with a unique stamp and times the answer that carries it.

- Latency: ping-pong round trips (one message in flight), in interleaved blocks
  (guidance, echo, echo, guidance, ...): p50, p90, p99, max and the ratios to the echo.
- Node CPU per message (psutil user+sys of the node process over a windowed stream).
- Sustained rate: odometry at 500 / 1000 / 2000 / 5000 Hz for a few seconds each, answers
  counted against messages sent; the highest rate with no lost answer (the measurer's
  achieved send rate is reported too: above it the sender, not the node, is the limit).
- Memory: RSS of the guidance node after 1,000 and after 100,000 messages.
"""

import gc
import statistics
import sys
import time
from typing import Any, Dict, List, Optional, Sequence

import common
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


def rate_run(m: harness.Measurer, name: str, rate: float, duration: float,
             grace: float = 0.5) -> Dict[str, Any]:
    """
    Send odometry at a steady ``rate`` Hz for ``duration`` s; count the answers.

    The sender sleeps until each send time and takes the answers straight from the
    subscription between sends (little CPU of the two cores). When it falls more than two
    periods behind (the OS did not wake it in time) it skips the missed slots instead of
    sending a catch-up burst: this measures a steady rate, not burst tolerance. Its
    achieved rate is reported; the measurer's collector is off during the run.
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
            if now - t_next > 2 * period:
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


def max_sustained(runs: List[Dict[str, Any]]) -> Optional[float]:
    """Return the highest rate with no dropped answer (rates tried in increasing order)."""
    best = None
    for run in runs:
        if run['dropped'] == 0 and run['sender_kept_up']:
            best = run['rate_hz']
        else:
            break
    return best


def run(quick: bool = False, results_dir: Optional[str] = None,
        source: bool = False) -> Dict[str, Any]:
    """Run benchmark 3, print its table, write ``node.json``; return the result."""
    if quick:
        samples, block, rates, duration = 40, 10, [200.0, 500.0], 0.3
        mem_points, echo_stream = (50, 300), 200
    else:
        samples, block, rates, duration = 3000, 50, [500.0, 1000.0, 2000.0, 5000.0], 3.0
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
        rate_runs = {'guidance': [], 'echo': []}
        for i, rate in enumerate(rates):
            for name in (('echo', 'guidance') if i % 2 == 0 else ('guidance', 'echo')):
                rate_runs[name].append(rate_run(m, name, rate, duration))
        sustained = {name: max_sustained(runs) for name, runs in rate_runs.items()}
        echo_cost = stream(m, 'echo', echo_stream, proc=echo)
        mem = stream(m, 'guidance', mem_points[-1], checkpoints=mem_points, proc=guidance)
        rss_first = mem['rss_bytes_at'].get(mem_points[0])
        rss_last = mem['rss_bytes_at'].get(mem_points[-1])
        memory = {'after_messages': mem_points, 'rss_bytes': [rss_first, rss_last],
                  'growth_bytes': (rss_last - rss_first) if rss_first and rss_last else None,
                  'ratio': common.ratio(rss_last, rss_first) if rss_first else None,
                  'echo_rss_bytes': harness.rss_bytes(echo)}
        alive = {'guidance': guidance.poll() is None, 'echo': echo.poll() is None}
    finally:
        if m is not None:
            m.close()
        for proc in procs:
            harness.stop(proc)
    targets = [
        common.target('node: round-trip p50 guidance / echo', ratios['p50'], 1.15, '<='),
        common.target('node: round-trip p99 guidance / echo', ratios['p99'], 1.3, '<='),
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
        'rate_runs': rate_runs,
        'max_sustained_rate_hz': sustained,
        'throughput_windowed': {'guidance': {k: v for k, v in mem.items()
                                             if k != 'rss_bytes_at'},
                                'echo': {k: v for k, v in echo_cost.items()
                                         if k != 'rss_bytes_at'}},
        'node_cpu_us_per_msg': {'guidance': mem['node_cpu_us_per_msg'],
                                'echo': echo_cost['node_cpu_us_per_msg']},
        'memory': memory,
        'processes_alive_at_end': alive,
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
    for g, e in zip(rate_runs['guidance'], rate_runs['echo']):
        rows.append((f'{g["rate_hz"]:.0f} Hz: answered / sent',
                     f'{g["answered"]}/{g["sent"]}', f'{e["answered"]}/{e["sent"]}', '',
                     f'(sender {g["achieved_send_rate_hz"]:.0f} / '
                     f'{e["achieved_send_rate_hz"]:.0f} Hz)'))
    rows.append(('max sustained rate', sustained['guidance'], sustained['echo'], '', 'Hz'))
    rows.append((f'RSS after {mem_points[0]:,} / {mem_points[-1]:,} msgs',
                 f'{(rss_first or 0) / 2**20:.1f} / {(rss_last or 0) / 2**20:.1f}',
                 f'{(memory["echo_rss_bytes"] or 0) / 2**20:.1f}',
                 memory['ratio'], 'MiB'))
    common.print_table('3. Guidance node vs bare echo node (odometry -> desired_attitude, '
                       'real processes, loopback DDS)', rows,
                       ('measure', 'guidance', 'echo', 'ratio', 'unit'))
    common.print_targets(targets)
    print(f'  -> {path}')
    result['path'] = path
    return result


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Command line: ``python bench/bench_node.py [--quick] [--source] [--results DIR]``."""
    return common.cli(run, __doc__, argv, nodes=True)


if __name__ == '__main__':
    sys.exit(main())
