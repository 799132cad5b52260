"""ament_python package wmr_dualloop; also installable with pip (console scripts in bin/)."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'wmr_dualloop'
NODE_EXECUTABLES = ('lmpc_node', 'force_controller_node', 'plant_sim_node', 'link_node',
                    'recorder_node', 'foxglove_node')

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/config/campaigns', glob('config/campaigns/*.yaml')),
        # The robots the package ships: each MJCF with its parameter file beside it.
        ('share/' + package_name + '/config/robots', glob('config/robots/*')),
        ('share/' + package_name + '/config/tuning', glob('config/tuning/*.yaml')),
        ('share/' + package_name + '/config/foxglove', glob('config/foxglove/*.json')),
        # `ros2 run` looks in lib/<package>: colcon puts the console scripts there (setup.cfg),
        # pip puts them in bin/, so these shims make `ros2 run` work after `pip install .` too.
        ('lib/' + package_name, ['scripts/' + name for name in NODE_EXECUTABLES]),
    ],
    python_requires='>=3.11',
    install_requires=[
        'numpy>=1.26',
        'scipy>=1.11',
        'pyyaml>=6',
        'qpsolvers>=4.4',
        'clarabel>=0.9',
        'matplotlib>=3.8',
        'tqdm>=4.66',
        'mcap>=1.6',
        'rosbags>=0.11',
    ],
    extras_require={
        # On a ROS 2 Jazzy install these come from the distribution; pip users take the wheels.
        'ros': ['ros-jazzy-rclpy[fastrtps]', 'ros-jazzy-common-interfaces'],
        'solvers': ['daqp', 'quadprog', 'osqp'],
        # wmr-campaign: runs on Dask distributed, writes its table as Parquet.
        'campaign': ['dask>=2024.1', 'distributed>=2024.1', 'pyarrow>=15'],
        # wmr-tune: Optuna's study on the campaign's cluster (with the extra campaign).
        'tune': ['optuna>=4.0'],
        # The live view: the Foxglove bridge (foxglove_node, wmr-launch --foxglove), and the
        # protocol client and process figures of its tests and wmr-foxglove-bench.
        'viz': ['foxglove-sdk>=0.30', 'websockets>=13', 'psutil>=5.9'],
        # The nonlinear MPC baseline (controller: nmpc).
        'nmpc': ['casadi>=3.6'],
        # The MuJoCo plant (plant.engine: mujoco) and wmr-robot.
        'mujoco': ['mujoco>=4.0'],
        'test': ['pytest', 'flake8', 'hypothesis', 'mcap-ros2-support>=0.6',
                 'colcon-common-extensions'],
    },
    zip_safe=True,
    maintainer='wmr_dualloop maintainers',
    maintainer_email='maintainers@wmr-dualloop.org',
    description='Dual closed-loop LMPC-AISMC trajectory tracking of a differential-drive WMR',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'wmr-experiment = wmr_dualloop.tools.experiment:main',
            'wmr-bench = wmr_dualloop.tools.bench:main',
            'wmr-launch = wmr_dualloop.tools.launch:main',
            'wmr-graph-bench = wmr_dualloop.tools.graph_bench:main',
            'wmr-analyze = wmr_dualloop.tools.analyze:main',
            'wmr-link-study = wmr_dualloop.tools.link_study:main',
            'wmr-fault-study = wmr_dualloop.tools.faults:main',
            'wmr-condition-study = wmr_dualloop.tools.condition_study:main',
            'wmr-campaign = wmr_dualloop.tools.campaign:main',
            'wmr-campaign-bench = wmr_dualloop.tools.campaign_bench:main',
            'wmr-tune = wmr_dualloop.tools.tune:main',
            'wmr-foxglove-bench = wmr_dualloop.tools.foxglove_bench:main',
            'wmr-baselines = wmr_dualloop.tools.baselines:main',
            'wmr-identify = wmr_dualloop.tools.identify:main',
            'wmr-robot = wmr_dualloop.tools.robot:main',
            'wmr-torque-gap-bench = wmr_dualloop.tools.torque_gap_bench:main',
        ] + [f'{name} = wmr_dualloop.nodes.executable:main' for name in NODE_EXECUTABLES],
    },
)
