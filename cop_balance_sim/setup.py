from setuptools import setup

package_name = 'cop_balance_sim'

setup(
    name=package_name,
    version='0.1.0',
    packages=[package_name],
    package_data={package_name: ['urdf/*.urdf']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/urdf',
         ['cop_balance_sim/urdf/cop_biped.urdf', 'cop_balance_sim/urdf/upright_biped.urdf']),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='cop_balance team',
    maintainer_email='team@cop-balance.invalid',
    description='pybullet and MuJoCo simulators of the cop_balance biped behind the topic '
                'contract.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'sim_node = cop_balance_sim.sim_node:main',
        ],
    },
)
