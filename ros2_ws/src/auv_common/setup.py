from setuptools import find_packages, setup

package_name = 'auv_common'

setup(
    name=package_name,
    version='0.2.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['fastdds.xml']},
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
        'pyyaml>=6,<7',
    ],
    zip_safe=True,
    maintainer='AUV GWO maintainers',
    maintainer_email='maintainers@auv-gwo.invalid',
    description='The shared ROS layer: QoS, stamps, frames, converters, parameters, node runner.',
    license='Apache-2.0',
)
