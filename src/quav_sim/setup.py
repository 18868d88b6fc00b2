"""ament_python package quav_sim; also installs with pip."""

from setuptools import find_packages, setup

package_name = 'quav_sim'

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
    description='Quadrotor fleet simulator with actuator fault schedule, and the in-process closed-loop engine.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'simulator_node = quav_sim.ros.simulator_node:main',
            'quav_node_host = quav_sim.ros.node_host_node:main',
            'recorder_node = quav_sim.record.recorder_node:main',
        ],
    },
)
