from glob import glob

from setuptools import find_packages, setup

package_name = 'bc_policy'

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
    description='Demonstrations, virtual demonstrations, behaviour cloning and the policy server.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'policy_server = bc_policy.policy_server:main',
            'train = bc_policy.train:main',
            'evaluate = bc_policy.evaluate:main',
        ],
    },
)
