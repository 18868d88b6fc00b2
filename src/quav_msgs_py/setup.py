"""ament_python package quav_msgs_py; also installs with pip."""

from setuptools import find_packages, setup

package_name = 'quav_msgs_py'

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
    description='quav-ftc: the numerical core (quav_core), the ROS 2 interface (quav_msgs_py) and the node runtime (quav_runtime).',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [],
    },
)
