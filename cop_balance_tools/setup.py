from glob import glob

from setuptools import setup

package_name = 'cop_balance_tools'

setup(
    name=package_name,
    version='0.1.0',
    packages=[package_name] + [f'{package_name}.{sub}' for sub in (
        'commands', 'nodes', 'bags', 'reports', 'runs', 'robot_tools')],
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
        ('share/' + package_name + '/config', glob('../config/*.yaml')),
        ('share/' + package_name + '/config/robots', glob('../config/robots/*')),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='cop_balance team',
    maintainer_email='team@cop-balance.invalid',
    description='Bring-up, recorder, bag tools, replay, reports and studies of cop_balance.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'recorder_node = cop_balance_tools.nodes.recorder_node:main',
            'markers_node = cop_balance_tools.nodes.markers_node:main',
            'wait_matched = cop_balance_tools.nodes.wait_matched:main',
            'cop-balance = cop_balance_tools.cli:main',
        ],
    },
)
