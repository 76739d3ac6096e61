"""
Benchmark 5: how the guidance node's per-message cost grows with the path length.

Paths of 10 → 100,000 waypoints (a lawnmower of 20 m legs), the vehicle on the middle
segment. In steady state (path accepted, following) the cost per odometry message should
not depend on the number of waypoints; the one-off cost of accepting a path may.

Three views, each against the 10-waypoint case of the same run, each timed in blocks
interleaved across the path lengths (so machine noise falls on all of them alike):

- core: ``Guidance.step`` (path manager + LOS law), ns per call, in process;
- node, in process: the ``guidance_node`` odometry callback (µs, p50 / p99), its 1 Hz
  diagnostics timer, and the one-off path handling;
- node processes over DDS: one ``guidance_node`` per path length, all alive together,
  round trip p50 / p99 in blocks interleaved across them and the echo node, each node's
  CPU per message over a windowed stream, and its RSS.
"""

import statistics
import sys
import time
from typing import Any, Dict, List, Optional, Sequence

import bench_node
import common
import ros_harness as harness

NAME = 'scaling'
NS = '/bench_scaling/guidance'
ECHO_NS = '/bench_scaling/echo'


def _track(waypoints: List[List[float]]):
    k = max(0, len(waypoints) // 2 - 1)
    return harness.segment_track(waypoints[k], waypoints[k + 1])


def core_step_cost(sizes: Sequence[int], calls: int, rounds: int = 6
                   ) -> Dict[int, Dict[str, float]]:
    """
    Return ``Guidance.step`` ns per call and ``set_path`` s for each path length.

    One ``Guidance`` per path length, timed in blocks interleaved across the lengths
    (order reversed every round); the median of the blocks.
    """
    from quatlos_ros.guidance import Guidance
    vel, att = (1.5, 0.05, 0.02), (1.0, 0.0, 0.0, 0.0)
    setups = {}
    for n in sizes:
        waypoints = harness.path_waypoints(n)
        track = _track(waypoints)
        guidance = Guidance()
        t0 = time.perf_counter()
        guidance.set_path(waypoints, position=track(0))
        setups[n] = (guidance, [tuple(track(i)) for i in range(calls)],
                     time.perf_counter() - t0)
    blocks = {n: [] for n in sizes}
    order = list(sizes)
    for _ in range(rounds):
        for n in order:
            guidance, positions, _ = setups[n]
            step = guidance.step
            t0 = time.perf_counter_ns()
            for p in positions:
                step(p, vel, att)
            blocks[n].append((time.perf_counter_ns() - t0) / calls)
        order.reverse()
    return {n: {'step_ns': statistics.median(blocks[n]), 'set_path_s': setups[n][2],
                'segment': setups[n][0].progress.segment} for n in sizes}


def node_in_process(sizes: Sequence[int], calls: int, rounds: int = 6
                    ) -> Dict[int, Dict[str, Any]]:
    """
    Time the real node's odometry callback and 1 Hz timer in process, per path length.

    One ``GuidanceNode`` per path length in one process, callbacks timed in blocks
    interleaved across the lengths (order reversed every round).
    """
    import rclpy
    from rclpy.context import Context
    from quatlos_ros.ros import wire
    from quatlos_ros.ros.guidance_node import GuidanceNode
    ctx = Context()
    rclpy.init(context=ctx)
    nodes = {}
    out = {}
    try:
        msgs, path_s = {}, {}
        for n in sizes:
            node = GuidanceNode(context=ctx)
            nodes[n] = node
            waypoints = harness.path_waypoints(n)
            track = _track(waypoints)
            node._last_position = track(0)
            t0 = time.perf_counter()
            node._on_path(harness.path_message(waypoints))
            path_s[n] = time.perf_counter() - t0
            # serialised, as the raw odometry subscription hands them to the callback
            msgs[n] = [wire.odometry_message(
                1_000_000_000 + i * 1_000_000, harness.WORLD_FRAME, harness.BODY_FRAME,
                track(i), (1.0, 0.0, 0.0, 0.0), (1.5, 0.05, 0.02)) for i in range(calls)]
        times = {n: [] for n in sizes}
        timer = {n: [] for n in sizes}
        per_round = max(1, calls // rounds)
        order = list(sizes)
        for r in range(rounds):
            for n in order:
                node = nodes[n]
                for msg in msgs[n][r * per_round:(r + 1) * per_round]:
                    t0 = time.perf_counter_ns()
                    node._on_odometry(msg)
                    times[n].append((time.perf_counter_ns() - t0) / 1e3)
                t0 = time.perf_counter_ns()
                node._on_diagnostics_timer()
                timer[n].append((time.perf_counter_ns() - t0) / 1e3)
            order.reverse()
        for n in sizes:
            out[n] = {'callback_us': common.latency_summary(times[n]),
                      'diagnostics_timer_us': statistics.median(timer[n]),
                      'path_handling_s': path_s[n], 'state': nodes[n].state}
    finally:
        for node in nodes.values():
            node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    return out


def node_over_dds(sizes: Sequence[int], samples: int, stream_count: int,
                  source: bool) -> Dict[int, Dict[str, Any]]:
    """
    One guidance process per path length, all alive at once, plus the echo node.

    Latency blocks are interleaved across all of them (the order reversed every round),
    so machine noise and drift fall on every path length alike. Then each node's CPU per
    message over a windowed stream, and its RSS.
    """
    names = {n: f'n{n}' for n in sizes}
    namespaces = {names[n]: f'{NS}_{n}' for n in sizes}
    namespaces['echo'] = ECHO_NS
    procs = {'echo': harness.spawn_echo(ECHO_NS)}
    m = None
    out = {}
    try:
        for n in sizes:
            procs[names[n]] = harness.spawn_guidance(namespaces[names[n]],
                                                     bench_node.GUIDANCE_PARAMS,
                                                     source=source)
        m = harness.Measurer(namespaces)
        if not m.wait_matched(timeout=40.0):
            raise RuntimeError('nodes did not come up:\n' + ''.join(
                harness.read_log(p) for p in procs.values()))
        accept = {}
        for n in sizes:
            waypoints = harness.path_waypoints(n)
            m.tracks[names[n]] = _track(waypoints)
            t0 = time.perf_counter()
            if not bench_node.set_path(m, names[n], namespaces[names[n]], waypoints,
                                       wait=10.0 + n * 2e-4):
                raise RuntimeError(f'no answer with {n} waypoints:\n'
                                   + harness.read_log(procs[names[n]]))
            accept[n] = time.perf_counter() - t0
        order = [names[n] for n in sizes] + ['echo']
        bench_node.latency_blocks(m, order, min(100, samples), 25)          # warm-up
        lat = bench_node.latency_blocks(m, order, samples, 50)
        echo = common.latency_summary(lat['echo']['rtt_us'])
        for n in sizes:
            name = names[n]
            cost = bench_node.stream(m, name, stream_count, proc=procs[name])
            g = common.latency_summary(lat[name]['rtt_us'])
            out[n] = {'rtt_us': g, 'echo_rtt_us': echo,
                      'p50_over_echo': common.ratio(g['p50'], echo['p50']),
                      'p99_over_echo': common.ratio(g['p99'], echo['p99']),
                      'lost': lat[name]['lost'],
                      'node_cpu_us_per_msg': cost['node_cpu_us_per_msg'],
                      'answers_per_s': cost['answers_per_s'],
                      'rss_bytes': harness.rss_bytes(procs[name]),
                      'path_publish_to_first_answer_s': accept[n]}
    finally:
        if m is not None:
            m.close()
        for proc in procs.values():
            harness.stop(proc)
    return out


def run(quick: bool = False, results_dir: Optional[str] = None,
        source: bool = False) -> Dict[str, Any]:
    """Run benchmark 5, print its table, write ``scaling.json``; return the result."""
    if quick:
        sizes, calls, samples, stream_count = [10, 1000], 200, 20, 200
    else:
        sizes, calls, samples, stream_count = [10, 100, 1000, 10000, 100000], 2000, 1500, 4000
    core = core_step_cost(sizes, calls)
    inproc = node_in_process(sizes, calls)
    dds = node_over_dds(sizes, samples, stream_count, source)
    first, last = sizes[0], sizes[-1]
    growth = {
        'core_step': common.ratio(core[last]['step_ns'], core[first]['step_ns']),
        'node_callback_p50': common.ratio(inproc[last]['callback_us']['p50'],
                                          inproc[first]['callback_us']['p50']),
        'node_diagnostics_timer': common.ratio(inproc[last]['diagnostics_timer_us'],
                                               inproc[first]['diagnostics_timer_us']),
        'rtt_p50': common.ratio(dds[last]['rtt_us']['p50'], dds[first]['rtt_us']['p50']),
        'rtt_p99': common.ratio(dds[last]['rtt_us']['p99'], dds[first]['rtt_us']['p99']),
        'node_cpu_per_msg': common.ratio(dds[last]['node_cpu_us_per_msg'] or 0.0,
                                         dds[first]['node_cpu_us_per_msg'] or 0.0),
    }
    label = f'{last:,} vs {first} waypoints'
    figures = [
        common.figure('node_cpu_per_msg_growth', f'scaling: node CPU per message, {last:,} '
                      'waypoints', dds[last]['node_cpu_us_per_msg'], 'µs',
                      dds[first]['node_cpu_us_per_msg'], f'{first} waypoints',
                      growth['node_cpu_per_msg']),
        common.figure('node_callback_p50_growth', f'scaling: node callback p50, {last:,} '
                      'waypoints', inproc[last]['callback_us']['p50'], 'µs',
                      inproc[first]['callback_us']['p50'], f'{first} waypoints',
                      growth['node_callback_p50']),
        common.figure('rtt_p50_growth', f'scaling: round trip p50, {last:,} waypoints',
                      dds[last]['rtt_us']['p50'], 'µs', dds[first]['rtt_us']['p50'],
                      f'{first} waypoints', growth['rtt_p50']),
    ]
    targets = [
        common.target(f'scaling: node CPU per message, {label} (no growth: <= 1.2x)',
                      growth['node_cpu_per_msg'], 1.2, '<=', 'node_cpu_per_msg_growth'),
        common.target(f'scaling: node callback p50, {label} (no growth: <= 1.2x)',
                      growth['node_callback_p50'], 1.2, '<=', 'node_callback_p50_growth'),
        common.target(f'scaling: round-trip p50, {label} (no growth: <= 1.2x)',
                      growth['rtt_p50'], 1.2, '<=', 'rtt_p50_growth'),
    ]
    result = {
        'params': {'waypoints': sizes, 'calls_in_process': calls, 'latency_samples': samples,
                   'stream_messages': stream_count, 'segment_length_m': 20.0,
                   'node_executable': harness.guidance_command(source)[0], 'quick': quick},
        'core': core,
        'node_in_process': inproc,
        'node_over_dds': dds,
        'growth_last_over_first': growth,
        'figures': figures,
        'targets': targets,
    }
    path = common.write_result(NAME, result, results_dir)
    rows = []
    for n in sizes:
        d, c, i = dds[n], core[n], inproc[n]
        rows.append((f'{n:,}', c['step_ns'] / 1e3, i['callback_us']['p50'],
                     i['callback_us']['p99'], i['diagnostics_timer_us'], d['rtt_us']['p50'],
                     d['rtt_us']['p99'], d['p50_over_echo'], d['node_cpu_us_per_msg'],
                     (d['rss_bytes'] or 0) / 2 ** 20, i['path_handling_s']))
    rows.append(('growth', growth['core_step'], growth['node_callback_p50'], '',
                 growth['node_diagnostics_timer'], growth['rtt_p50'], growth['rtt_p99'], '',
                 growth['node_cpu_per_msg'], '', ''))
    common.print_table(
        '5. Per-message cost vs path length (µs unless noted; growth = last / first)', rows,
        ('waypoints', 'core step', 'callback p50', 'callback p99', '1 Hz timer',
         'RTT p50', 'RTT p99', 'p50/echo', 'node CPU/msg', 'RSS MiB', 'path set-up s'))
    common.print_targets(targets)
    print(f'  -> {path}')
    result['path'] = path
    return result


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Command line: ``python bench/bench_scaling.py [--quick] [--source] [--results DIR]``."""
    return common.cli(run, __doc__, argv, nodes=True)


if __name__ == '__main__':
    sys.exit(main())
