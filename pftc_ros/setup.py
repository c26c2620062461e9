from pathlib import Path

from setuptools import find_packages, setup

package_name = 'pftc_ros'

# The project's config/ files this package's nodes and tools use, installed under
# share/pftc_ros/config/ with the repository's layout (relative references between them hold),
# so that a node started from any folder finds its defaults through the ament index.
CONFIG = Path(__file__).resolve().parent.parent / 'config'
config_files = {}
for sub in ['admire', 'scenarios', 'design', 'fault_sets', 'gains', 'campaigns']:
    for f in sorted((CONFIG / sub).rglob('*')):
        if f.is_file():
            rel = f.relative_to(CONFIG.parent)
            # relative to this folder, as colcon requires (setuptools runs from here)
            config_files.setdefault(f'share/{package_name}/{rel.parent}', []).append(
                str(Path('..') / rel))

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        *config_files.items(),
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
            'pftc-design = pftc_ros.cli.design:main',
            'pftc-report = pftc_ros.cli.report:main',
            'pftc-sweep = pftc_ros.cli.sweep:main',
            'pftc-envelope = pftc_ros.cli.envelope:main',
            'pftc-campaign = pftc_ros.cli.campaign:main',
            'pftc-controller = pftc_ros.ros.controller_node:main',
            'pftc-recorder = pftc_ros.ros.recorder_node:main',
            'pftc-container = pftc_ros.ros.container:main',
            'pftc-reference = pftc_ros.ros.reference_cli:main',
        ],
    },
)
