from glob import glob

from setuptools import find_packages
from setuptools import setup

package_name = 'roofbolter_control'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['py.typed']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Roofbolter control maintainers',
    maintainer_email='maintainers@roofbolter-control.org',
    description='Rotary speed controllers (SMC-INESO and comparison controllers) for the '
                'hydraulic roofbolter rotation system.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'controller_node = roofbolter_control.controller_node:main',
            'bench_update = roofbolter_control.bench:main',
        ],
    },
)
