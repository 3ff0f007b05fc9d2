
from setuptools import find_packages, setup

package_name = 'belt_common'

setup(
    name=package_name,
    version='0.2.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Belt assembly team',
    maintainer_email='dev@belt-assembly.invalid',
    description='Shared runtime code: kinematics, collision, bags, node helpers, parameters.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [],
    },
)
