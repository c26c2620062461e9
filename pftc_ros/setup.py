from setuptools import find_packages, setup

package_name = 'pftc_ros'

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
    description=('Passive fault-tolerant flight control: fault sets, LMI synthesis (Theorem 1/2 of '
                 'Yu and Zhang 2015, peak-to-peak and LQ/H-infinity baselines), certificates, '
                 'gains files, and the controller node.'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'pftc-design = pftc_ros.design:main',
            'pftc-report = pftc_ros.report:main',
            'pftc-sweep = pftc_ros.sweep:main',
            'pftc-envelope = pftc_ros.envelope_cli:main',
            'pftc-campaign = pftc_ros.campaign:main',
            'pftc-controller = pftc_ros.ros.controller_node:main',
            'pftc-recorder = pftc_ros.ros.recorder_node:main',
            'pftc-container = pftc_ros.ros.container:main',
        ],
    },
)
