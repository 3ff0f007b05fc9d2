from glob import glob

from setuptools import find_packages, setup

package_name = 'hybrid_controller'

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
    description='500 Hz hybrid position/force controller, compliant for human correction.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'hybrid_controller = hybrid_controller.hybrid_controller:main',
            'simulated_operator = hybrid_controller.simulated_operator:main',
            'teleop = hybrid_controller.teleop:main',
        ],
    },
)
