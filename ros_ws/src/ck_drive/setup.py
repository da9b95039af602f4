from setuptools import find_packages, setup

package_name = 'ck_drive'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/ck_drive']),
        ('share/ck_drive', ['package.xml']),
        ('share/ck_drive/launch', ['launch/ckdrive.launch.xml']),
    ],
    install_requires=['foxglove-sdk', 'mcap', 'numpy', 'PyYAML', 'setuptools', 'tqdm', 'zstandard'],
    extras_require={'test': ['pytest']},
    zip_safe=True,
    maintainer='ckdrive maintainers',
    maintainer_email='maintainers@ckdrive.invalid',
    description='Step schedule, scenarios, executors (direct, composed, processes), MCAP recorder and the ckdrive command line.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'recorder_node = ck_drive.recorder_node:main'
        ],
    },
)
