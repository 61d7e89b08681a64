from setuptools import find_packages, setup

package_name = 'auv_bench'

setup(
    name=package_name,
    version='0.2.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    # The PyPI distributions the code imports, as ranges that hold requirements.txt's pins.
    # Not here: rclpy and the message packages (from the ros-jazzy-* wheels, which a user
    # installs first: requirements.txt), the auv_* packages (this workspace: package.xml;
    # pip -e or colcon installs each) and setuptools (build time only).
    install_requires=[
        'numpy>=1.26,<3',  # 1.26: .venv-peers (mealpy pins numpy <= 1.26)
        'scipy>=1.11,<2',  # league: Friedman, Wilcoxon
        'matplotlib>=3.8,<4',
        'pyyaml>=6,<7',
        'rosbags>=0.11,<0.12',
        'mcap>=1.6,<2',
        'websockets>=13,<18',  # measure_live.py: a Foxglove WebSocket client
    ],
    # `auv-bench peers` only; mealpy pins numpy <= 1.26, so `make bench-peers` installs these
    # into a venv of their own (.venv-peers) rather than the project's.
    extras_require={'peers': ['mealpy==3.0.3', 'pygad==3.9.2', 'ompl==2.0.1', 'numpy==1.26.0',
                              'scipy==1.16.3', 'matplotlib==3.10.9', 'pyyaml==6.0.3']},
    zip_safe=True,
    maintainer='AUV GWO maintainers',
    maintainer_email='maintainers@auv-gwo.invalid',
    description='Benchmarks that print the figures of merit, and the peers harness.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'auv-bench = auv_bench:main',
        ],
    },
)
