from setuptools import find_packages
from setuptools import setup

package_name = 'roofbolter_ros'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['py.typed']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Roofbolter control maintainers',
    maintainer_email='maintainers@roofbolter-control.org',
    description='The ROS contract of the roofbolter rig: names, QoS, spin loop, node main, '
                'flow control, YAML loader.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={'console_scripts': []},
)
