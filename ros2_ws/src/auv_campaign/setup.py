from setuptools import find_packages, setup

package_name = 'auv_campaign'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml', 'README.md']),
    ],
    # The PyPI distributions the code imports, as ranges that hold requirements.txt's pins.
    # Not here: rclpy and the message packages (from the ros-jazzy-* wheels, which a user
    # installs first: requirements.txt), the auv_* packages (this workspace: package.xml;
    # pip -e or colcon installs each) and setuptools (build time only).
    install_requires=[
        'numpy>=1.26,<3',  # 1.26: .venv-peers (mealpy pins numpy <= 1.26)
        'matplotlib>=3.8,<4',
        'pyyaml>=6,<7',
        'distributed>=2024.8',  # requirements.txt: dask[distributed]
    ],
    zip_safe=True,
    maintainer='AUV GWO maintainers',
    maintainer_email='maintainers@auv-gwo.invalid',
    description='Monte Carlo campaigns of auv-mission runs on Dask.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'auv-campaign = auv_campaign.cli:main',
        ],
    },
)
