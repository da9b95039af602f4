from setuptools import find_packages, setup

package_name = 'ck_master_ctrl_pkg'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/ck_master_ctrl_pkg']),
        ('share/ck_master_ctrl_pkg', ['package.xml']),
    ],
    install_requires=['setuptools'],
    extras_require={'test': ['pytest']},
    zip_safe=True,
    maintainer='ckdrive maintainers',
    maintainer_email='maintainers@ckdrive.invalid',
    description='Master position controller node and its pure control law (position loop, velocity feedforward, speed PI, DOB compensation) plus the baseline PID.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'master_node = ck_master_ctrl_pkg.master_node:main'
        ],
    },
)
