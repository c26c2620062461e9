from setuptools import find_packages, setup

package_name = 'fault_injector_ros'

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
    maintainer='PFTC project',
    maintainer_email='pftc@example.org',
    description='Actuator fault specifications and the fault-injection service node.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'fault-injector = fault_injector_ros.ros.injector_node:main',
            'fault-inject = fault_injector_ros.ros.cli:main',
        ],
    },
)
