"""
Benchmark 6: the lockstep cycle of the two nodes against a bare rclpy ping-pong pair.

Both pairs run as two processes on loopback DDS, one after the other, in interleaved
rounds (the order alternating), and exchange the same messages with the same QoS:
``/clock`` then ``odom`` (Odometry) out, ``desired_attitude`` (QuaternionStamped) with
the same stamp back, the next cycle on its arrival.

- ``nodes_with_clock``: ``simulator_node`` (lockstep, publish_clock) and ``guidance_node``
  (use_sim_time), the demo's set-up, following a long lawnmower path;
- ``bare_with_clock``: ``pinger_node.py`` (the simulator's exchange, no simulation) and
  ``echo_node.py --clock`` (the guidance's subscriptions and publisher, no guidance);
- the same two without ``/clock``;
- ``nodes_rclpy_executor_with_clock``: the nodes spinning rclpy's
  ``SingleThreadedExecutor`` (``QUATLOS_EXECUTOR=single_threaded``, what the bare pair
  spins) instead of their own ``LeanExecutor``: what the executor changes.

Cycles per second from the odometry stamps (0.1 s of simulation time per cycle) sampled
by a light observer over a window after a warm-up; the figure is nodes / bare per round
(issue 13, item 1: >= 0.9). Per cycle, each process's CPU time by thread (the Python
main thread runs the executor, the callbacks and the serialisation; Fast DDS's own
threads the transport), and in process the physics and guidance step of one cycle. With
``--profile`` (on at full size) one more run of each pair is sampled by py-spy (native
stacks, idle included) and the main threads' time is split by what they were doing.
"""

import os
import subprocess
import sys
import tempfile
import timeit
from typing import Any, Dict, List, Optional, Sequence, Tuple

import common
import profiling
import ros_harness as harness

NAME = 'lockstep'
NS = '/bench_lockstep'
#: Simulation time per cycle at the simulator's default odom_rate (10 Hz), s.
SIM_STEP_PER_CYCLE = 0.1
#: (pair, with /clock, the nodes' executor) per set-up; the first two are the figure of
#: issue 13, item 1. The last runs the nodes on rclpy's SingleThreadedExecutor (what the
#: bare pair spins), the nodes' executor before the lean one (quatlos_ros.ros.executor).
SETUPS: Dict[str, Tuple[str, bool, str]] = {
    'nodes_with_clock': ('nodes', True, 'lean'),
    'bare_with_clock': ('bare', True, ''),
    'nodes_without_clock': ('nodes', False, 'lean'),
    'bare_without_clock': ('bare', False, ''),
    'nodes_rclpy_executor_with_clock': ('nodes', True, 'single_threaded'),
}
#: A path long enough that the measured window lies inside the mission (about 1,580 m).
PATH_WAYPOINTS = 80
#: Seconds of py-spy sampling per profiled run (100 Hz: enough samples of the busy time).
PROFILE_WINDOW = 8.0


def domains(count: int) -> List[int]:
    """Return one DDS domain per pair: this process's and the next ones (each its /clock)."""
    base = int(os.environ['ROS_DOMAIN_ID'])
    return [base + k for k in range(count)]


class Pair:
    """
    One pair of processes in a DDS domain of its own, exchanging or paused.

    All pairs are started together and stay alive; one exchanges at a time. A pair is
    paused through its own interface, so no entity is added to its wait sets:
    ``guidance/enable`` false for the nodes (the simulator then advances once per
    lockstep timeout, 1 s), the ``paused`` parameter of ``pinger_node.py`` for the bare
    pair. Resuming waits until the stamps move again (the nodes: up to a lockstep
    timeout).
    """

    def __init__(self, setup: str, domain: int, source: bool) -> None:
        """Start the two processes and the observer; nothing runs until :meth:`start`."""
        self.setup = setup
        self.kind, clock, self.executor = SETUPS[setup]
        self.procs: Dict[str, subprocess.Popen] = {}
        self.sampler: Optional[harness.OdometrySampler] = None
        self._client = None
        try:
            self._spawn(clock, domain, source)
        except Exception:
            self.close()
            raise

    def _spawn(self, clock: bool, domain: int, source: bool) -> None:
        if self.kind == 'nodes':
            env = {'QUATLOS_EXECUTOR': self.executor}
            self.procs['guidance'] = harness.spawn_node(
                'guidance_node', NS, {'use_sim_time': clock}, source, domain, env)
            self.procs['simulator'] = harness.spawn_node(
                'simulator_node', NS, {'lockstep': True, 'publish_clock': clock}, source,
                domain, env)
        else:
            self.procs['guidance'] = harness.spawn_script(
                'echo_node.py', NS, ['--clock'] if clock else [], domain)
            self.procs['simulator'] = harness.spawn_script(
                'pinger_node.py', NS, [] if clock else ['--no-clock'], domain)
        self.sampler = harness.OdometrySampler(NS, domain=domain)

    def logs(self) -> str:
        """Return the end of both processes' logs."""
        return ''.join(harness.read_log(p) for p in self.procs.values())

    def start(self) -> None:
        """Wait for the odometry, send the path (nodes), wait until the stamps move."""
        sampler = self.sampler
        if not sampler.spin_until(lambda: sampler.odom_sub.get_publisher_count() > 0, 30.0):
            raise RuntimeError(f'{self.setup}: the simulator side did not come up:\n'
                               + self.logs())
        if self.kind != 'nodes':
            if not sampler.spin_until(sampler.moving, 20.0):
                raise RuntimeError(f'{self.setup}: no exchange:\n' + self.logs())
            return
        # Sent again while the vehicle has not moved: a reliable volatile sample can be
        # lost while discovery completes (the simulator holds until the first answer).
        for _ in range(6):
            if not harness.publish_path(sampler.node, sampler.spin_for, NS,
                                        harness.path_waypoints(PATH_WAYPOINTS)):
                raise RuntimeError(f'{self.setup}: guidance_node did not subscribe to '
                                   'waypoints:\n' + self.logs())
            if sampler.spin_until(sampler.moving, 4.0):
                return
        raise RuntimeError(f'{self.setup}: the lockstep never started:\n' + self.logs())

    def _request(self, client: Any, request: Any, what: str) -> None:
        if not client.wait_for_service(timeout_sec=10.0):
            raise RuntimeError(f'{self.setup}: no {what} service:\n' + self.logs())
        future = client.call_async(request)
        if not self.sampler.spin_until(future.done, 10.0):
            raise RuntimeError(f'{self.setup}: {what} did not answer:\n' + self.logs())

    def _set_paused(self, paused: bool) -> None:
        if self.kind == 'nodes':
            from std_srvs.srv import SetBool
            if self._client is None:
                self._client = self.sampler.node.create_client(SetBool,
                                                               f'{NS}/guidance/enable')
            self._request(self._client, SetBool.Request(data=not paused), 'guidance/enable')
        else:
            from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
            from rcl_interfaces.srv import SetParameters
            if self._client is None:
                self._client = self.sampler.node.create_client(
                    SetParameters, f'{NS}/bench_pinger/set_parameters')
            value = ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=paused)
            self._request(self._client, SetParameters.Request(
                parameters=[Parameter(name='paused', value=value)]), 'set_parameters')

    def pause(self) -> None:
        """Halt the exchange."""
        self._set_paused(True)

    def resume(self, timeout: float = 10.0) -> None:
        """Resume the exchange; return once the stamps move again (10 cycles on)."""
        self.sampler.poll()
        start = self.sampler.samples[-1][1] if self.sampler.samples else 0.0
        self._set_paused(False)
        if not self.sampler.spin_until(
                lambda: self.sampler.samples and self.sampler.samples[-1][1] > start + 1.0,
                timeout):
            raise RuntimeError(f'{self.setup}: did not resume:\n' + self.logs())

    def _latest(self) -> Tuple[float, float]:
        self.sampler.poll()
        return self.sampler.samples[-1]

    def measure(self, settle: float, window: float,
                profile_dir: Optional[str] = None) -> Dict[str, Any]:
        """
        Resume, settle, measure cycles per second and CPU per cycle over ``window``, pause.

        With ``profile_dir``, py-spy samples both processes during the window
        (:mod:`profiling`).
        """
        self.resume()
        spies: Dict[str, profiling.Spy] = {}
        try:
            self.sampler.spin_for(settle)
            if profile_dir:
                spies = {role: profiling.Spy(proc.pid, os.path.join(
                    profile_dir, f'{self.setup}-{role}.txt')) for role, proc in self.procs.items()}
            cpu0 = {role: harness.thread_cpu_seconds(p) for role, p in self.procs.items()}
            w0, s0 = self._latest()
            self.sampler.spin_for(window)
            w1, s1 = self._latest()
            cpu1 = {role: harness.thread_cpu_seconds(p) for role, p in self.procs.items()}
            profiles = {role: spy.finish() for role, spy in spies.items()}
        finally:
            for spy in spies.values():
                spy.close()
            self.pause()
        cycles = int(round((s1 - s0) / SIM_STEP_PER_CYCLE))
        result: Dict[str, Any] = {
            'cycles': cycles, 'wall_s': w1 - w0,
            'cycles_per_s': cycles / (w1 - w0) if w1 > w0 and cycles else None,
            'real_time_factor': (s1 - s0) / (w1 - w0) if w1 > w0 and cycles else None,
            'cpu_us_per_cycle': {
                role: {name: (cpu1[role].get(name, 0.0) - t) / cycles * 1e6
                       for name, t in cpu0[role].items()} if cycles else {}
                for role in self.procs},
        }
        if profiles:
            result['profile'] = profiles
        return result

    def alive(self) -> bool:
        """Return whether both processes are still running."""
        return all(p.poll() is None for p in self.procs.values())

    def close(self) -> None:
        """Stop both processes (by PID) and the observer."""
        try:
            if self.sampler is not None:
                self.sampler.close()
        finally:
            for proc in self.procs.values():
                harness.stop(proc)


# ------------------------------------------------------------------ in process

def in_process_costs(number: int) -> Dict[str, float]:
    """Return µs per call of what one lockstep cycle computes, measured in process."""
    from quatlos_ros.guidance import Guidance
    from quatlos_ros.ros import conversions, wire
    from quatlos_ros.sim import AUVSimulator
    sim = AUVSimulator()
    sim.set_command((1.0, 0.0, 0.0, 0.0), 1.5)
    guidance = Guidance()
    guidance.set_path(harness.path_waypoints(10), position=(5.0, 0.0, 10.0))
    pos, vel, att = (5.0, 0.3, 10.2), (1.5, 0.05, 0.02), (1.0, 0.0, 0.0, 0.0)

    def odometry_round_trip() -> None:
        conversions.odometry_to_state(conversions.make_odometry(
            conversions.seconds_to_stamp(1.0), 'world_ned', 'base_link_frd', pos, att, vel))

    def odometry_wire_round_trip() -> None:
        # what the nodes do per cycle: serialise (simulator), read and check (guidance)
        fields = wire.read_odometry(wire.odometry_message(1_000_000_000, 'world_ned',
                                                          'base_link_frd', pos, att, vel))
        conversions.check_odometry(fields[4], fields[5])
    return {
        'physics_one_cycle': min(timeit.repeat(
            lambda: sim.advance(SIM_STEP_PER_CYCLE), number=number, repeat=3)) / number * 1e6,
        'guidance_step': min(timeit.repeat(
            lambda: guidance.step(pos, vel, att), number=number, repeat=3)) / number * 1e6,
        'odometry_build_and_convert': min(timeit.repeat(
            odometry_round_trip, number=number, repeat=3)) / number * 1e6,
        'odometry_wire_write_and_read': min(timeit.repeat(
            odometry_wire_round_trip, number=number, repeat=3)) / number * 1e6,
    }


# ------------------------------------------------------------------------- run

def _paired(runs: Dict[str, List[Dict[str, Any]]], a: str, b: str) -> Dict[str, float]:
    return common.summary([common.ratio(x['cycles_per_s'], y['cycles_per_s'])
                           for x, y in zip(runs[a], runs[b])])


def _median_of(runs: List[Dict[str, Any]], key: str) -> Optional[float]:
    values = [r[key] for r in runs if r.get(key) is not None]
    return common.summary(values)['median'] if values else None


def _cpu_table(runs: List[Dict[str, Any]]) -> Dict[str, Dict[str, float]]:
    """Median CPU µs per cycle per process and thread group over ``runs``."""
    out: Dict[str, Dict[str, float]] = {}
    for role in ('simulator', 'guidance'):
        names = sorted({n for r in runs for n in r['cpu_us_per_cycle'].get(role, {})})
        table = {n: common.summary([r['cpu_us_per_cycle'][role].get(n, 0.0)
                                    for r in runs])['median'] for n in names}
        out[role] = {n: v for n, v in table.items() if v >= 0.5}
        out[role]['total'] = sum(table.values())
    return out


def measure_pairs(setups: Sequence[str], rounds: int, settle: float, window: float,
                  source: bool, profile_window: float = 0.0,
                  profile_dir: Optional[str] = None
                  ) -> Tuple[Dict[str, List[Dict[str, Any]]], Dict[str, Any], bool]:
    """
    Start every pair, then measure one at a time, round after round (order alternating).

    Returns the windows per set-up, the profiled window per set-up (the first two set-ups,
    with ``profile_dir``), and whether every process was alive at the end.
    """
    pairs: Dict[str, Pair] = {}
    try:
        for setup, domain in zip(setups, domains(len(setups))):
            pairs[setup] = Pair(setup, domain, source)
        for pair in pairs.values():
            pair.start()
            pair.pause()
        runs: Dict[str, List[Dict[str, Any]]] = {name: [] for name in setups}
        for rnd in range(rounds):
            for name in (setups if rnd % 2 == 0 else setups[::-1]):
                runs[name].append(pairs[name].measure(settle, window))
        profiles = {}
        if profile_dir:
            for name in setups[:2]:
                profiles[name] = pairs[name].measure(settle, profile_window, profile_dir)
        return runs, profiles, all(p.alive() for p in pairs.values())
    finally:
        for pair in pairs.values():
            pair.close()


def run(quick: bool = False, results_dir: Optional[str] = None, source: bool = False,
        profile: Optional[bool] = None) -> Dict[str, Any]:
    """Run benchmark 6, print its table, write ``lockstep.json``; return the result."""
    if quick:
        rounds, settle, window, setups, number = 2, 0.1, 0.4, list(SETUPS)[:2], 20
    else:
        rounds, settle, window, setups, number = 12, 0.2, 1.2, list(SETUPS), 500
    profile = (not quick) if profile is None else profile
    with tempfile.TemporaryDirectory(prefix='bench-lockstep-') as folder:
        runs, profiles, alive = measure_pairs(
            setups, rounds, settle, window, source, PROFILE_WINDOW,
            folder if profile and profiling.py_spy() else None)
    costs = in_process_costs(number)
    ratio = _paired(runs, 'nodes_with_clock', 'bare_with_clock')
    ratio_no_clock = (_paired(runs, 'nodes_without_clock', 'bare_without_clock')
                      if 'bare_without_clock' in runs else None)
    ratio_rclpy = (_paired(runs, 'nodes_rclpy_executor_with_clock', 'bare_with_clock')
                   if 'nodes_rclpy_executor_with_clock' in runs else None)
    rate = {name: _median_of(r, 'cycles_per_s') for name, r in runs.items()}
    cpu = {name: _cpu_table(r) for name, r in runs.items()}
    rtf = _median_of(runs['nodes_with_clock'], 'real_time_factor')
    budget = None
    if rate['nodes_with_clock'] and rate['bare_with_clock']:
        cycle_us = 1e6 / rate['nodes_with_clock']
        bare_us = 1e6 / rate['bare_with_clock']
        compute = costs['physics_one_cycle'] + costs['guidance_step']
        budget = {'cycle': cycle_us, 'bare_pair_cycle': bare_us,
                  'physics_in_process': costs['physics_one_cycle'],
                  'guidance_step_in_process': costs['guidance_step'],
                  'node_wiring_beyond_bare': cycle_us - bare_us - compute}
    figures = [
        common.figure('cycles_per_s_over_bare',
                      'lockstep: simulator_node + guidance_node cycles/s, /clock + '
                      'use_sim_time', rate['nodes_with_clock'], 'cycles/s',
                      rate['bare_with_clock'], 'bare rclpy ping-pong pair, same exchange',
                      ratio['median']),
        common.figure('real_time_factor', 'lockstep: real-time factor (demo set-up)', rtf,
                      'sim s / wall s'),
    ]
    pair_cpu = {name: cpu[name]['simulator']['total'] + cpu[name]['guidance']['total']
                for name in ('nodes_with_clock', 'bare_with_clock')}
    # CPU per cycle of both processes: less sensitive to the load of a shared machine
    # than cycles/s (a ping-pong pair's cycle is at least its two processes' CPU).
    figures.append(common.figure(
        'cpu_per_cycle_over_bare', 'lockstep: CPU per cycle, both processes, /clock',
        pair_cpu['nodes_with_clock'], 'µs', pair_cpu['bare_with_clock'],
        'bare rclpy ping-pong pair'))
    if ratio_rclpy:
        rclpy_cpu = (cpu['nodes_rclpy_executor_with_clock']['simulator']['total']
                     + cpu['nodes_rclpy_executor_with_clock']['guidance']['total'])
        figures.append(common.figure(
            'cycles_per_s_rclpy_executor_over_bare',
            "lockstep: nodes on rclpy's SingleThreadedExecutor cycles/s, /clock",
            rate['nodes_rclpy_executor_with_clock'], 'cycles/s', rate['bare_with_clock'],
            'bare rclpy ping-pong pair', ratio_rclpy['median']))
        figures.append(common.figure(
            'cpu_per_cycle_rclpy_executor_over_bare',
            "lockstep: CPU per cycle, nodes on rclpy's SingleThreadedExecutor, /clock",
            rclpy_cpu, 'µs', pair_cpu['bare_with_clock'], 'bare rclpy ping-pong pair'))
    if ratio_no_clock:
        figures.append(common.figure(
            'cycles_per_s_over_bare_without_clock', 'lockstep: nodes cycles/s without /clock',
            rate['nodes_without_clock'], 'cycles/s', rate['bare_without_clock'],
            'bare pair without /clock', ratio_no_clock['median']))
    targets = [
        common.target('lockstep: nodes / bare ping-pong pair, cycles per second (/clock, '
                      'same run)', ratio['median'], 0.9, '>=', 'cycles_per_s_over_bare'),
        common.target('lockstep: two-node real-time factor (demo set-up)', rtf, 100.0, '>=',
                      'real_time_factor'),
    ]
    result = {
        'params': {'rounds': rounds, 'settle_s': settle, 'window_s': window,
                   'setups': setups, 'path_waypoints': PATH_WAYPOINTS,
                   'sim_seconds_per_cycle': SIM_STEP_PER_CYCLE,
                   'node_executables': [harness.node_command('guidance_node', source)[0],
                                        harness.node_command('simulator_node', source)[0]],
                   'quick': quick, 'profile_window_s': PROFILE_WINDOW if profiles else None},
        'runs': runs,
        'cycles_per_s': rate,
        'ratio_nodes_over_bare': ratio,
        'ratio_nodes_over_bare_without_clock': ratio_no_clock,
        'ratio_nodes_rclpy_executor_over_bare': ratio_rclpy,
        'real_time_factor': rtf,
        'cpu_us_per_cycle': cpu,
        'in_process_us': costs,
        'cycle_budget_us': budget,
        'profile': profiles,
        'cycle_split_us': cycle_split(profiles, cpu),
        'processes_alive_at_end': alive,
        'figures': figures,
        'targets': targets,
    }
    path = common.write_result(NAME, result, results_dir)
    _print(result)
    print(f'  -> {path}')
    result['path'] = path
    return result


def _print(result: Dict[str, Any]) -> None:
    rate, cpu = result['cycles_per_s'], result['cpu_us_per_cycle']
    rows = []
    for name, runs in result['runs'].items():
        values = ', '.join(f'{r["cycles_per_s"]:.0f}' for r in runs if r['cycles_per_s'])
        rows.append((name, rate[name], f'runs: {values}', 'cycles/s'))
    for key, label in (('ratio_nodes_over_bare', 'nodes / bare, with /clock'),
                       ('ratio_nodes_over_bare_without_clock', 'nodes / bare, no /clock'),
                       ('ratio_nodes_rclpy_executor_over_bare',
                        "nodes on rclpy's executor / bare, /clock")):
        r = result[key]
        if r:
            rows.append((label, r['median'], f'{r["min"]:.3g}–{r["max"]:.3g}',
                         'ratio (paired per round)'))
    rows.append(('real-time factor (demo set-up)', result['real_time_factor'], '', 'x'))
    common.print_table('6. Lockstep: simulator_node + guidance_node vs a bare rclpy '
                       'ping-pong pair', rows, ('set-up', 'median', 'range', 'unit'))
    rows = []
    for name, table in cpu.items():
        for role in ('simulator', 'guidance'):
            parts = ', '.join(f'{k} {v:.0f}' for k, v in table[role].items() if k != 'total')
            rows.append((name, role, table[role]['total'], parts))
    common.print_table('   CPU per cycle by process and thread (µs)', rows,
                       ('set-up', 'process', 'total', 'by thread'))
    budget = result['cycle_budget_us']
    if budget:
        common.print_table('   cycle budget (µs)', [(k, v) for k, v in budget.items()],
                           ('part', 'µs'))
    for name, split in result['cycle_split_us'].items():
        rows = [(role, category, v['share_of_busy'], v['us'])
                for role, table in split.items() for category, v in table.items()
                if v['share_of_busy'] >= 0.005]
        common.print_table(f"   where the main threads' CPU goes, {name} (py-spy shares of "
                           'the busy samples x main-thread CPU per cycle)', rows,
                           ('process', 'activity', 'share', 'µs/cycle'))
    common.print_targets(result['targets'])


def cycle_split(profiles: Dict[str, Any], cpu: Dict[str, Dict[str, Dict[str, float]]]
                ) -> Dict[str, Dict[str, Dict[str, Dict[str, float]]]]:
    """
    Split each main thread's CPU per cycle by activity.

    py-spy's shares of the busy samples (a profiled window is slowed by the sampling, its
    shares are not) times the main thread's CPU per cycle in the unprofiled windows.
    """
    return {name: {role: profiling.split_us(prof, cpu.get(name, {}).get(role, {}).get(
        'main', 0.0)) for role, prof in run.get('profile', {}).items()}
        for name, run in profiles.items()}


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Command line: ``python bench/bench_lockstep.py [--quick] [--source] [--results DIR]``."""
    return common.cli(run, __doc__, argv, nodes=True)


if __name__ == '__main__':
    sys.exit(main())
