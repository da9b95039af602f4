from setuptools import find_packages, setup

package_name = 'ck_analysis'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/ck_analysis']),
        ('share/ck_analysis', ['package.xml']),
    ],
    install_requires=['control', 'distributed', 'markdown', 'matplotlib', 'mcap', 'mcap-ros2-support', 'numpy', 'pyarrow', 'PyYAML', 'scipy', 'setuptools', 'tqdm', 'zstandard'],
    extras_require={'test': ['pytest']},
    zip_safe=True,
    maintainer='ckdrive maintainers',
    maintainer_email='maintainers@ckdrive.invalid',
    description='The ckdrive Python API and CLI; MCAP replay analysis, metrics, ISO 230-2, error budget, design checks, tuners and the paper report.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'ckdrive = ck_analysis.cli:console_main'
        ],
    },
)
