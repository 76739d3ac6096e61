"""
Point a copy of the tree's mutmut configuration at the ROS edge (``make mutation-ros``).

``make mutation`` mutates the ROS-free core against ``test/unit`` (``[mutmut]`` in
setup.cfg). The ROS edge's tests need rclpy, so ``make mutation-ros`` runs mutmut in a
copy of the tree (``out/mutation-ros``) with a venv of its own; this rewrites that copy's
``[mutmut]`` section: only the given modules are mutated, only the given tests run, and
the mutants are forked from mutmut's fork server (see ``configure``). The other settings
(the copied files, the timeout, the Hypothesis profile) stay as the core's.

    python mutation/ros_config.py out/mutation-ros/setup.cfg
        --mutate quatlos_ros/ros/wire.py --tests test/node/test_wire.py
"""

import argparse
import configparser
import os
import shutil
import sys

#: The last run's selection, in the copy: a different one discards the copy's verdicts.
SELECTION = '.mutation-ros-selection'


def configure(path: str, mutate: list, tests: list) -> None:
    """Rewrite ``[mutmut]`` of the setup.cfg at ``path`` for ``mutate`` and ``tests``."""
    outside = [m for m in mutate if not m.startswith('quatlos_ros/ros/')]
    if outside:
        raise SystemExit(f'not in quatlos_ros/ros/ (make mutation covers the core): '
                         f'{" ".join(outside)}')
    root = os.path.dirname(os.path.abspath(path))
    missing = [p for p in mutate + tests if not os.path.exists(os.path.join(root, p))]
    if missing:
        raise SystemExit(f'no such file in {root}: {" ".join(missing)}')
    # mutmut mutates a file again only when its source changes, not when only_mutate
    # does: a new selection starts from a fresh copy of the mutants.
    selection = '\n'.join(['mutate'] + mutate + ['tests'] + tests + ['forkserver']) + '\n'
    record = os.path.join(root, SELECTION)
    try:
        with open(record, encoding='utf-8') as f:
            same = f.read() == selection
    except OSError:
        same = False
    if not same:
        shutil.rmtree(os.path.join(root, 'out', 'mutation', 'mutants'), ignore_errors=True)
    with open(record, 'w', encoding='utf-8') as f:
        f.write(selection)
    config = configparser.ConfigParser(interpolation=None)
    config.optionxform = str            # mutmut's keys are lower case already; keep them
    with open(path, encoding='utf-8') as f:
        config.read_file(f)
    section = config['mutmut']
    section['only_mutate'] = '\n' + '\n'.join(mutate)
    section.pop('do_not_mutate', None)     # the core's exclusions are not in ros/
    section['pytest_add_cli_args_test_selection'] = '\n' + '\n'.join(tests)
    # A process that has started rclpy cannot fork a working one (DDS's threads are not
    # carried over: the child hangs in its first rclpy.init); mutmut's fork server forks
    # every mutant from a process that has only imported the tests.
    section['process_isolation'] = 'forkserver'
    with open(path, 'w', encoding='utf-8') as f:
        config.write(f)


def main(argv=None) -> int:
    """Parse the command line and rewrite the section; return the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('setup_cfg')
    parser.add_argument('--mutate', nargs='+', required=True, help='modules to mutate')
    parser.add_argument('--tests', nargs='+', required=True, help='tests to run')
    args = parser.parse_args(argv)
    configure(args.setup_cfg, args.mutate, args.tests)
    return 0


if __name__ == '__main__':
    sys.exit(main())
