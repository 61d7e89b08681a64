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
    install_requires=['setuptools'],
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
