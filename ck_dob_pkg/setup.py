from setuptools import find_packages, setup

package_name = 'ck_dob_pkg'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/ck_dob_pkg']),
        ('share/ck_dob_pkg', ['package.xml']),
    ],
    install_requires=['setuptools'],
    extras_require={'test': ['pytest']},
    zip_safe=True,
    maintainer='ckdrive maintainers',
    maintainer_email='maintainers@ckdrive.invalid',
    description='Disturbance observer node and its pure discrete estimator.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'dob_node = ck_dob_pkg.dob_node:main'
        ],
    },
)
