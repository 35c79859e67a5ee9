from setuptools import find_packages
from setuptools import setup

package_name = 'roofbolter_analysis'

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
    description='Recording, replay, recovery, scoring and figures for the roofbolter runs.',
    license='Apache-2.0',
    extras_require={
        'test': [
            'pytest',
            'websockets',
        ],
    },
    entry_points={
        'console_scripts': [
            'recorder = roofbolter_analysis.recorder_node:main',
            'replay = roofbolter_analysis.replay_node:main',
            'score = roofbolter_analysis.scoring:main',
            'recover = roofbolter_analysis.recover:main',
            'bag_info = roofbolter_analysis.recover:info_main',
            'bench_scoring = roofbolter_analysis.bench_scoring:main',
            'run_scenario = roofbolter_analysis.launcher:main',
            'compare = roofbolter_analysis.compare:main',
            'bench_graph = roofbolter_analysis.bench_graph:main',
            'pingpong = roofbolter_analysis.pingpong:main',
            'live_view = roofbolter_analysis.live_view:main',
            'netlab = roofbolter_analysis.netlab:main',
            'bench_net = roofbolter_analysis.bench_net:main',
        ],
    },
)
