from setuptools import find_packages, setup

package_name = 'auv_bag'

setup(
    name=package_name,
    version='0.1.0',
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
        'pyyaml>=6,<7',
        'rosbags>=0.11,<0.12',
        'mcap>=1.6,<1.7',  # writer.py reaches its internals: see test_architecture.py
        'zstandard>=0.22,<1',
        "backports.zstd>=1.0,<2; python_version < '3.14'",  # as rosbags requires it
        'foxglove-sdk>=0.30,<0.31',
    ],
    zip_safe=True,
    maintainer='AUV GWO maintainers',
    maintainer_email='maintainers@auv-gwo.invalid',
    description='rosbag2 (MCAP) record, replay, info, recover and convert for any ROS 2 graph.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'auv-record = auv_bag.record_node:main',
            'auv-replay = auv_bag.replay_node:main',
            'auv-bag = auv_bag.cli:main',
            'auv-foxglove = auv_bag.foxglove_node:main',
        ],
    },
)
