from setuptools import find_packages, setup

package_name = 'ck_slave_force_pkg'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/ck_slave_force_pkg']),
        ('share/ck_slave_force_pkg', ['package.xml']),
    ],
    install_requires=['setuptools'],
    extras_require={'test': ['pytest']},
    zip_safe=True,
    maintainer='ckdrive maintainers',
    maintainer_email='maintainers@ckdrive.invalid',
    description='Slave preload force-loop node and its pure control law (fixed or adaptive preload).',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'slave_node = ck_slave_force_pkg.slave_node:main'
        ],
    },
)
