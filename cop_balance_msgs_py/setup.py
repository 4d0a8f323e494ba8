from setuptools import setup

package_name = 'cop_balance_msgs_py'

setup(
    name=package_name,
    version='0.1.0',
    packages=[package_name],
    package_data={package_name: ['fastdds.xml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='cop_balance team',
    maintainer_email='team@cop-balance.invalid',
    description='Topic contract of cop_balance (standard message types only).',
    license='Apache-2.0',
)
