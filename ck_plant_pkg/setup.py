from setuptools import find_packages, setup

package_name = 'ck_plant_pkg'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/ck_plant_pkg']),
        ('share/ck_plant_pkg', ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='ckdrive maintainers',
    maintainer_email='maintainers@ckdrive.invalid',
    description='Plant integrator and cutting-force injector nodes of the CK61250 dual-motor rack drive, with their pure models.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'plant_node = ck_plant_pkg.plant_node:main',
            'injector_node = ck_plant_pkg.injector_node:main'
        ],
    },
)
