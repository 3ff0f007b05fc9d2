from glob import glob

from setuptools import find_packages, setup

package_name = 'sim_bridge'

setup(
    name=package_name,
    version='0.2.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/parameters', glob('parameters/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Belt assembly team',
    maintainer_email='dev@belt-assembly.invalid',
    description='The simulated cell: PyBullet UR10e, task board and belt, on UR driver topics.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'sim = sim_bridge.sim:main',
            'pull_experiment = sim_bridge.pull_experiment:main',
        ],
    },
)
