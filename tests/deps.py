"""Import name -> package.xml key -> PyPI distribution: the table test_architecture.py checks.

Every third-party module a package imports (its installed code, and its own tests) must be found
here, so its package.xml declares ``KEYS[name].key`` and its setup.py requires
``KEYS[name].dist``. test_architecture.py checks this table too: each entry is imported by some
package, and each distribution named here is installed in the project's venv (or is one of
``EXTRAS``) and provides that import name.

Keys: the rosdep key where one exists (``python3-numpy``, ...); ROS packages (rclpy, message
packages) are keyed by their own names. The PyPI-only libraries get rosdep's pip-key spelling,
``python3-<pypi-name>-pip``: no rosdep index is reachable here, so these keys cannot be looked up;
``rosdep install`` would need them added to a rosdep source (as rosdistro's python.yaml spells
its ``*-pip`` keys) before it can resolve them. requirements.txt pins them all from PyPI.
"""

from __future__ import annotations

from typing import NamedTuple


class Dep(NamedTuple):
    key: str                 # what package.xml names
    dist: str | None         # the PyPI distribution setup.py requires; None: not from PyPI


# ROS packages come from the ros-jazzy-* wheels (requirements.txt: ros-jazzy-rclpy,
# ros-jazzy-common-interfaces), which a user installs before the workspace; setup.py does not
# require them (their names on an index are not the import names, and colcon/rosdep resolve
# them from package.xml).
ROS_PACKAGES = ('rclpy', 'rcl_interfaces', 'builtin_interfaces', 'rosgraph_msgs', 'std_msgs',
                'std_srvs', 'geometry_msgs', 'nav_msgs', 'sensor_msgs', 'trajectory_msgs',
                'visualization_msgs', 'diagnostic_msgs')

# An import name may be dotted (``backports.zstd``: ``backports`` is a namespace package);
# the longest matching prefix wins.
KEYS: dict[str, Dep] = {
    **{name: Dep(name, None) for name in ROS_PACKAGES},
    # rosdep keys
    'numpy': Dep('python3-numpy', 'numpy'),
    'scipy': Dep('python3-scipy', 'scipy'),
    'yaml': Dep('python3-yaml', 'pyyaml'),
    'matplotlib': Dep('python3-matplotlib', 'matplotlib'),
    'pytest': Dep('python3-pytest', 'pytest'),
    # PyPI only: rosdep's pip-key spelling (no rosdep index reachable here to confirm them)
    'threadpoolctl': Dep('python3-threadpoolctl-pip', 'threadpoolctl'),
    'mcap': Dep('python3-mcap-pip', 'mcap'),
    'rosbags': Dep('python3-rosbags-pip', 'rosbags'),
    'zstandard': Dep('python3-zstandard-pip', 'zstandard'),
    'backports.zstd': Dep('python3-backports-zstd-pip', 'backports.zstd'),
    'foxglove': Dep('python3-foxglove-sdk-pip', 'foxglove-sdk'),
    'distributed': Dep('python3-distributed-pip', 'distributed'),  # dask[distributed]
    'websockets': Dep('python3-websockets-pip', 'websockets'),
    'hypothesis': Dep('python3-hypothesis-pip', 'hypothesis'),
    'mealpy': Dep('python3-mealpy-pip', 'mealpy'),
    'pygad': Dep('python3-pygad-pip', 'pygad'),
    'ompl': Dep('python3-ompl-pip', 'ompl'),
    'nevergrad': Dep('python3-nevergrad-pip', 'nevergrad'),
}

# Distributions a package requires only through an extra (setup.py extras_require), not in
# install_requires: the peers libraries live in .venv-peers (`make bench-peers`), not in .venv,
# since mealpy pins numpy <= 1.26. package.xml still declares them (auv_bench imports them,
# lazily).
EXTRAS: dict[str, str] = {'mealpy': 'peers', 'pygad': 'peers', 'ompl': 'peers',
                          'nevergrad': 'optimizers'}


def lookup(module: str) -> tuple[str, Dep] | None:
    """The table's entry (import name, Dep) for a dotted module name, or None."""
    parts = module.split('.')
    for n in range(len(parts), 0, -1):
        name = '.'.join(parts[:n])
        if name in KEYS:
            return name, KEYS[name]
    return None
