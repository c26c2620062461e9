from setuptools import find_packages, setup

package_name = 'viz_bridge_ros'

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
    description=('Streams attitude and control surfaces of the simulated aircraft to rerun (Unit 2 '
                 'of the paper) and to FlightGear (its native FDM packets).'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'viz-bridge = viz_bridge_ros.ros.bridge_node:main',
            'flightgear-bridge = viz_bridge_ros.ros.flightgear_node:main',
        ],
    },
)
