from glob import glob

from setuptools import find_packages, setup

package_name = 'rcdpr_planner'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/launch', glob('launch/*.py')),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='rcdpr developers',
    maintainer_email='dev@rcdpr.example.org',
    description=open('package.xml').read().split('<description>')[1].split('</description>')[0],
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'planner_node = rcdpr_planner.planner_node:main',
            'executor_node = rcdpr_planner.executor_node:main',
            'sim_pulley_driver = rcdpr_planner.sim_pulley_driver:main',
            'sim_winch_driver = rcdpr_planner.sim_winch_driver:main',
            'cell_controller = rcdpr_planner.cell_controller:main',
            'bringup = rcdpr_planner.bringup:main',
        ],
        # `rcdpr bringup`: the core's command line takes subcommands from this group, so it
        # need not know this package
        'rcdpr.commands': ['bringup = rcdpr_planner.bringup'],
    },
)
