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
    install_requires=['setuptools'],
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
