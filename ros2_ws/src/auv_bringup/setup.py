from pathlib import Path

from setuptools import find_packages, setup

package_name = 'auv_bringup'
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
        *package_files('missions'),
        *package_files('config'),
    ],
    # The PyPI distributions the code imports, as ranges that hold requirements.txt's pins.
    # Not here: rclpy and the message packages (from the ros-jazzy-* wheels, which a user
    # installs first: requirements.txt), the auv_* packages (this workspace: package.xml;
    # pip -e or colcon installs each) and setuptools (build time only).
    install_requires=[
        'numpy>=1.26,<3',  # 1.26: .venv-peers (mealpy pins numpy <= 1.26)
        'pyyaml>=6,<7',
    ],
    zip_safe=True,
    maintainer='AUV GWO maintainers',
    maintainer_email='maintainers@auv-gwo.invalid',
    description='Missions, the mission launcher with its monitor, its in-process twin, the demo.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'auv-mission = auv_bringup.mission:main',
            'auv-vehicle = auv_bringup.vehicle_node:main',
        ],
    },
)
