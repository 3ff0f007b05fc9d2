from glob import glob

from setuptools import find_packages, setup

package_name = 'belt_planner'

setup(
    name=package_name,
    version='0.2.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/parameters', glob('parameters/*.yaml')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Belt assembly team',
    maintainer_email='dev@belt-assembly.invalid',
    description='TrajOpt-style belt-force-constrained planner, Hunt-Crossley identification.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'planner = belt_planner.planner:main',
            'generate_paths = belt_planner.generate_paths:main',
            'identify = belt_planner.identify:main',
        ],
    },
)
