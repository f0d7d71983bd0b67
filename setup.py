"""Setup script of the flex_deploy_sim ament_python package."""

from glob import glob
import os

from setuptools import find_packages
from setuptools import setup

package_name = 'flex_deploy_sim'
here = os.path.dirname(os.path.abspath(__file__))


def _files(pattern):
    """Return the files matching ``pattern`` (relative to this directory), sorted."""
    return sorted(
        os.path.relpath(path, here)
        for path in glob(os.path.join(here, pattern))
        if os.path.isfile(path)
    )


setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    # Interface definitions the recorder needs and the ROS 2 wheels lack (tf2_msgs).
    package_data={package_name: ['recording/vendored/README.md',
                                 'recording/vendored/share/tf2_msgs/msg/*']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config',
         _files('config/*.yaml') + _files('config/README.md')),
        ('share/' + package_name + '/config/scenarios', _files('config/scenarios/*.yaml')),
        ('share/' + package_name + '/config/foxglove', _files('config/foxglove/*.json')),
        ('share/' + package_name + '/launch', _files('launch/*.launch.py')),
        ('share/' + package_name + '/rviz', _files('rviz/*.rviz')),
    ],
    install_requires=['setuptools'],
    # The sweep's optional cluster backend: pip install flex_deploy_sim[dask]; the
    # foxglove_bridge executable's WebSocket server: pip install flex_deploy_sim[foxglove].
    extras_require={'dask': ['distributed'], 'foxglove': ['foxglove-sdk>=0.30.3']},
    zip_safe=True,
    maintainer='flex_deploy_sim maintainers',
    maintainer_email='maintainers@flex-deploy-sim.org',
    description='Deployment dynamics of flexible space structures, as a ROS 2 package.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'sim_node = flex_deploy_sim.ros.sim_node:main',
            'attitude_hold = flex_deploy_sim.ros.attitude_hold:main',
            'replay = flex_deploy_sim.ros.replay:main',
            'warm_up = flex_deploy_sim.studies.warm_up:main',
            'foxglove_bridge = flex_deploy_sim.ros.foxglove_bridge:main',
        ],
    },
)
