"""ament_python package quav_controller; also installs with pip."""

from setuptools import find_packages, setup

package_name = 'quav_controller'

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
    maintainer='quav-ftc developers',
    maintainer_email='dev@quav-ftc.invalid',
    description='Distributed consensus formation controllers for quadrotors: Nussbaum fault-tolerant, PID and AFO baselines.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'controller_node = quav_controller.controller_node:main',
        ],
    },
)
