from pathlib import Path

from setuptools import find_packages, setup

package_name = 'auv_planner'
here = Path(__file__).parent


def package_files(folder):
    """Install every file under `folder` to share/<package>/<folder>, keeping the tree."""
    out = []
    for path in sorted((here / folder).rglob('*')):
        if path.is_file():
            rel = path.relative_to(here)
            out.append((f'share/{package_name}/{rel.parent}', [str(rel)]))
    return out


setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['data/*']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        *package_files('scenarios'),
    ],
    # The PyPI distributions the code imports, as ranges that hold requirements.txt's pins.
    # Not here: rclpy and the message packages (from the ros-jazzy-* wheels, which a user
    # installs first: requirements.txt), the auv_* packages (this workspace: package.xml;
    # pip -e or colcon installs each) and setuptools (build time only).
    install_requires=[
        'numpy>=1.26,<3',  # 1.26: .venv-peers (mealpy pins numpy <= 1.26)
        'scipy>=1.11,<2',
        'pyyaml>=6,<7',
        'matplotlib>=3.8,<4',
        'threadpoolctl>=3.1,<4',
    ],
    # `make test` and `make bench` install it: Nevergrad's optimisers
    # (auv_planner.nevergrad_adapter), for its tests and `auv-bench league`; it shares the main
    # venv's numpy
    extras_require={'optimizers': ['nevergrad==1.0.12']},
    zip_safe=True,
    maintainer='AUV GWO maintainers',
    maintainer_email='maintainers@auv-gwo.invalid',
    description='Scenario contract, path cost (eqs. 33-38), GWO and GA planners, planner node.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'auv-plan = auv_planner.cli:main',
            'auv-planner = auv_planner.planner_node:main',
        ],
        # the optimisers (auv_planner.optimizers): BUILTIN there lists the same entries
        'auv_planner.optimizers': [
            'gwo = auv_planner.optimizers:gwo_optimizer',
            'ga = auv_planner.optimizers:ga_optimizer',
            'pso-gwo = auv_planner.pso_gwo:pso_gwo_optimizer',
            'i-gwo = auv_planner.igwo:igwo_optimizer',
            'nevergrad = auv_planner.nevergrad_adapter:nevergrad_family',
        ],
    },
)
