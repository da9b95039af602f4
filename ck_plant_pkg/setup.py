import atexit
import os
import shutil
import sys
import tempfile
from pathlib import Path

from setuptools import find_packages, setup

package_name = 'ck_plant_pkg'

# The extension ck_plant_pkg._kernels is compiled from the kernel sources (ck_plant_pkg/aot.py): numba's
# on-disk cache of the JIT kernels is keyed on dynamics.py only and may predate an edited helper, so the
# build gets an empty cache directory of its own. The build's temporary files go in one folder removed at
# its end: numba.pycc's compiler probes leave a folder with temp.c or temp.cxx behind in the temporary
# folder at every build.
build_tmp_dir = tempfile.mkdtemp(prefix='ck_plant_pkg-build-')
atexit.register(shutil.rmtree, build_tmp_dir, True)
os.environ['NUMBA_CACHE_DIR'] = os.path.join(build_tmp_dir, 'numba-cache')
tempfile.tempdir = build_tmp_dir
sys.path.insert(0, str(Path(__file__).resolve().parent))
from ck_plant_pkg.aot import extension  # noqa: E402

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    ext_modules=[extension()],
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/ck_plant_pkg']),
        ('share/ck_plant_pkg', ['package.xml']),
    ],
    install_requires=['numba', 'numpy', 'setuptools'],
    extras_require={'test': ['pytest']},
    zip_safe=False,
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
