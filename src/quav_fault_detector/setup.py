"""ament_python package quav_fault_detector; also installs with pip."""

from setuptools import find_packages, setup

package_name = 'quav_fault_detector'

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
    description='Auxiliary state observer and Theorem 1 threshold actuator fault detector for quadrotors.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'fault_detector_node = quav_fault_detector.fault_detector_node:main',
        ],
    },
)
