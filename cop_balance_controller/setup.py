from setuptools import setup

package_name = 'cop_balance_controller'

setup(
    name=package_name,
    version='0.1.0',
    packages=[package_name],
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='cop_balance team',
    maintainer_email='team@cop-balance.invalid',
    description='CoP feedback balance controller (Ito et al., IFAC 2003) and the desired-CoP '
                'trajectory: numpy core, plant models, nodes.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'controller_node = cop_balance_controller.controller_node:main',
            'trajectory_node = cop_balance_controller.trajectory_node:main',
        ],
    },
)
