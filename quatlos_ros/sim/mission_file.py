"""
Mission files: read and check a ``config/mission_*.yaml``, find one by name (ROS-free).

The one loader of the demo, ``send_mission`` and the ``sweep`` command. The format::

    mission:
      name: survey                 # optional; default: the file name
      frame_id: world_ned          # optional; the path's frame (the guidance's world_frame)
      max_sim_time: 600.0          # optional, s of simulation time (the demo's budget), > 0
      waypoints:                   # at least two [x, y, z], m, in frame_id (NED: z down)
        - [0.0, 0.0, 2.0]
        - [80.0, 0.0, 6.0]

The ``mission:`` level may be left out (the file is then that mapping). A malformed file
raises :class:`MissionFileError` naming the file, the key and the offending value; an
unknown key is a warning naming the closest known one. PyYAML is imported only when a
file is read, so the modules that use this one import without it (``pytest test/unit``
needs no yaml). The package's missions are found without the ament index (this is the
sim room): in ``share/quatlos_ros/config`` of every ``AMENT_PREFIX_PATH`` entry, of this
interpreter's prefix and of the prefix this module is installed in, then the source tree.
"""

import difflib
import math
import os
import sys
from typing import Any, Dict, List, Sequence

import numpy as np

PACKAGE = 'quatlos_ros'
#: The keys of a mission and the defaults of the optional ones.
DEFAULTS = {'name': None, 'frame_id': 'world_ned', 'max_sim_time': 1800.0}
KEYS = tuple(DEFAULTS) + ('waypoints',)
#: Where the package's missions live, relative to its share folder (and the source tree).
CONFIG = 'config'


class MissionFileError(ValueError):
    """A mission file that cannot be used; ``str(e)`` names the file, the key, the value."""


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _waypoints(value: Any, where: str) -> np.ndarray:
    """Check ``mission.waypoints`` item by item; return them as an (N, 3) float array."""
    key = 'mission.waypoints'
    if not isinstance(value, (list, tuple)):
        raise MissionFileError(f'{where}: {key!r} must be a list of [x, y, z] points; got '
                               f'{value!r}')
    for i, point in enumerate(value):
        if not isinstance(point, (list, tuple)) or len(point) != 3:
            raise MissionFileError(f'{where}: {key}[{i}] must be [x, y, z] (3 numbers); '
                                   f'got {point!r}')
        for j, coordinate in enumerate(point):
            if not _number(coordinate):
                raise MissionFileError(f'{where}: {key}[{i}][{j}] must be a number; got '
                                       f'{coordinate!r}')
            if not math.isfinite(coordinate):
                raise MissionFileError(f'{where}: {key}[{i}][{j}] must be finite; got '
                                       f'{coordinate!r}')
    if len(value) < 2:
        raise MissionFileError(f'{where}: {key!r} needs at least two [x, y, z] points; '
                               f'got {len(value)}')
    return np.asarray(value, dtype=float)        # (N, 3): each point was checked above


def parse_mission(data: Any, where: str) -> Dict[str, Any]:
    """
    Check the YAML data of a mission file (``where`` names it in the messages).

    Returns ``name``, ``frame_id``, ``max_sim_time`` (s), ``waypoints`` ((N, 3) m) and
    ``warnings`` (unknown keys); raises :class:`MissionFileError`.
    """
    if not isinstance(data, dict):
        raise MissionFileError(f"{where}: expected a mapping with the key 'mission'; got "
                               f'{type(data).__name__} {data!r}'[:300])
    mission = data.get('mission', data)
    if not isinstance(mission, dict):
        raise MissionFileError(f"{where}: 'mission' must be a mapping of {', '.join(KEYS)}; "
                               f'got {mission!r}'[:300])
    warnings = []
    for key in mission:
        if key not in KEYS:
            close = difflib.get_close_matches(str(key), KEYS, n=1)
            hint = f"; did you mean 'mission.{close[0]}'?" if close else ''
            warnings.append(f"unknown key 'mission.{key}' ignored{hint}")
    if 'waypoints' not in mission:
        found = f" ({'; '.join(warnings)})" if warnings else ''
        raise MissionFileError(f"{where}: missing key 'mission.waypoints' (a list of at least "
                               f'two [x, y, z]){found}')
    warnings = [f'{where}: {w}' for w in warnings]
    name = mission.get('name', os.path.splitext(os.path.basename(where))[0])
    frame_id = mission.get('frame_id', DEFAULTS['frame_id'])
    max_sim_time = mission.get('max_sim_time', DEFAULTS['max_sim_time'])
    for key, value in (('name', name), ('frame_id', frame_id)):
        if not isinstance(value, str):
            raise MissionFileError(f"{where}: 'mission.{key}' must be a string; got {value!r}")
    if not _number(max_sim_time) or not math.isfinite(max_sim_time) or max_sim_time <= 0:
        raise MissionFileError(f"{where}: 'mission.max_sim_time' must be a number of seconds "
                               f'> 0; got {max_sim_time!r}')
    return {'name': name, 'frame_id': frame_id, 'max_sim_time': float(max_sim_time),
            'waypoints': _waypoints(mission['waypoints'], where), 'warnings': warnings}


def load_yaml(path: str) -> Any:
    """
    Return the contents of the YAML file ``path``.

    Raises ``OSError`` if it cannot be read and :class:`MissionFileError` (a ValueError)
    naming the file if it is not valid YAML.
    """
    import yaml
    with open(path, encoding='utf-8') as f:
        try:
            return yaml.safe_load(f)
        except yaml.YAMLError as exc:
            raise MissionFileError(f'{path}: not valid YAML: {exc}') from None


def load_mission(path: str) -> Dict[str, Any]:
    """
    Read a mission file; raise :class:`MissionFileError` if it is missing or malformed.

    Returns what :func:`parse_mission` does, plus ``file`` (the absolute path).
    """
    try:
        data = load_yaml(path)
    except OSError as exc:
        raise MissionFileError(f'{path}: cannot read the mission file: {exc.strerror}') \
            from None
    mission = parse_mission(data, path)
    mission['file'] = os.path.abspath(path)
    return mission


def config_folders() -> List[str]:
    """Return the folders holding the package's missions: installed shares first, source last."""
    here = os.path.dirname(os.path.abspath(__file__))
    package_root = os.path.dirname(os.path.dirname(here))      # site-packages, or source
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    prefixes.append(sys.prefix)
    if os.path.basename(package_root) in ('site-packages', 'dist-packages'):
        # <prefix>/lib/pythonX.Y/site-packages/quatlos_ros/sim: the prefix installed into.
        prefixes.append(os.path.dirname(os.path.dirname(os.path.dirname(package_root))))
    folders = [os.path.join(prefix, 'share', PACKAGE, CONFIG) for prefix in prefixes]
    folders.append(os.path.join(package_root, CONFIG))
    folders = [os.path.normpath(f) for f in folders]
    return [f for i, f in enumerate(folders) if f not in folders[:i]]


def package_config_file(name: str) -> str:
    """Return ``config/<name>`` of the package: the first of :func:`config_folders` with it."""
    folders = config_folders()
    for folder in folders:
        path = os.path.join(folder, name)
        if os.path.isfile(path):
            return path
    return os.path.join(folders[-1], name)


def _candidates(name: str) -> Sequence[str]:
    stem = name[:-len('.yaml')] if name.endswith('.yaml') else name
    names = [stem + '.yaml']
    if not stem.startswith('mission_'):
        names.append(f'mission_{stem}.yaml')
    return names


def find_mission(name_or_path: str) -> str:
    """
    Return the mission file ``name_or_path`` names: an existing path, else a package mission.

    ``mission_square``, ``square`` and ``mission_square.yaml`` all name
    ``config/mission_square.yaml`` of the installed package (or of the source tree). Raises
    :class:`MissionFileError` listing the package's missions when nothing matches.
    """
    if os.path.isfile(name_or_path):
        return name_or_path
    if os.sep not in name_or_path:
        for folder in config_folders():
            for candidate in _candidates(name_or_path):
                path = os.path.join(folder, candidate)
                if os.path.isfile(path):
                    return path
    known = sorted({os.path.splitext(f)[0] for folder in config_folders()
                    if os.path.isdir(folder) for f in os.listdir(folder)
                    if f.startswith('mission_') and f.endswith('.yaml')})
    raise MissionFileError(f'{name_or_path}: no such mission file, nor a mission of the '
                           f"package (known: {', '.join(known) or 'none'})")
