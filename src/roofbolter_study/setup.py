from setuptools import find_packages
from setuptools import setup

package_name = 'roofbolter_study'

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
    description='In-process runs of the nine controllers without ROS (batch, noise sweep, '
                'the measurements behind DEVIATIONS.md) and the Monte Carlo studies: sampled '
                'plants, Dask runner, equal-budget tuning, robustness margins, study report.',
    license='Apache-2.0',
    extras_require={
        'test': [
            'pytest',
        ],
    },
    entry_points={
        'console_scripts': [
            'batch = roofbolter_study.batch:main',
            'noise_sweep = roofbolter_study.noise_sweep:main',
            'study = roofbolter_study.study:main',
            'tune = roofbolter_study.tune:main',
            'margins = roofbolter_study.margins:main',
            'verdict = roofbolter_study.campaign:main',
            'study_report = roofbolter_study.report:main',
        ],
    },
)
