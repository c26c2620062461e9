from pathlib import Path

from setuptools import find_packages, setup

package_name = 'fault_injector_ros'

# The project's config/ files this package's nodes and tools use, installed under
# share/fault_injector_ros/config/ with the repository's layout (relative references between them hold),
# so that a node started from any folder finds its defaults through the ament index.
CONFIG = Path(__file__).resolve().parent.parent / 'config'
config_files = {}
for sub in ['scenarios']:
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
    description='Actuator fault specifications and the fault-injection service node.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'fault-injector = fault_injector_ros.ros.injector_node:main',
            'fault-inject = fault_injector_ros.ros.cli:main',
        ],
    },
)
