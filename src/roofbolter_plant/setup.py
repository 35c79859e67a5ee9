from glob import glob
import os

from setuptools import find_packages
from setuptools import setup

package_name = 'roofbolter_plant'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['py.typed']},
    data_files=[
        ('share/ament_index/resource_index/packages',
            ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        (os.path.join('share', package_name, 'config'), glob('config/*.yaml')),
        (os.path.join('share', package_name, 'scenarios'), glob('scenarios/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Roofbolter control maintainers',
    maintainer_email='maintainers@roofbolter-control.org',
    description='Simulated rotation system of a hydraulic roofbolter (plant, scenarios, node).',
    license='Apache License, Version 2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'plant_node = roofbolter_plant.plant_node:main',
        ],
    },
)
