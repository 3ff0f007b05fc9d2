from setuptools import find_packages, setup

package_name = 'belt_client'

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
    maintainer='Belt assembly team',
    maintainer_email='dev@belt-assembly.invalid',
    description='A Python client that drives a running simulated cell, one episode at a time.',
    license='Apache-2.0',
    tests_require=['pytest'],
)
