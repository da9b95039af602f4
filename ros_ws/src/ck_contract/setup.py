from setuptools import find_packages, setup

package_name = 'ck_contract'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={'ck_contract': ['config/*.yaml', 'config/*.xml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/ck_contract']),
        ('share/ck_contract', ['package.xml']),
        ('share/ck_contract/config', ['ck_contract/config/ck61250.yaml', 'ck_contract/config/fastdds_profiles.xml']),
    ],
    install_requires=['PyYAML', 'setuptools'],
    extras_require={'test': ['pytest']},
    zip_safe=True,
    maintainer='ckdrive maintainers',
    maintainer_email='maintainers@ckdrive.invalid',
    description='Shared contract of the drive graph: topics, joint names, frames, QoS, parameters and their validation, lockstep helpers.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [

        ],
    },
)
