"""ament_python package ftx8_sim: builds with colcon on a ROS 2 Jazzy install and with pip."""
import glob

from setuptools import find_packages, setup

PACKAGE = "ftx8_sim"
#: the repository's config/, relative to this file (installed as share/<package>/config)
CONFIG = "../../config/"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
        # the simulator's and the experiments' default config (ftx8_interfaces_py.config.default_config_dir)
        ("share/" + PACKAGE + "/config", sorted(glob.glob(CONFIG + "*.yaml"))),
        ("share/" + PACKAGE + "/config/scenarios", sorted(glob.glob(CONFIG + "scenarios/*.yaml"))),
    ],
    # rclpy and the message packages come from ROS (apt on a full install, the pinned
    # ros-* wheels in requirements.txt here), so they are not listed as pip requirements.
    install_requires=["ftx8_interfaces_py", "ftx8_control", "numpy", "scipy", "matplotlib", "mcap", "dask",
                      "distributed", "pyarrow", "foxglove-sdk", "tqdm", "pyyaml", "mujoco"],
    zip_safe=True,
    maintainer="ftx8 developers",
    maintainer_email="ftx8@example.org",
    description=open("package.xml").read().split("<description>")[1].split("</description>")[0],
    license="Apache-2.0",
    entry_points={"console_scripts": [
        # NODE_ENTRY_POINTS (node executables, e.g. "name = ftx8_sim.nodes.module:main")
        "ftx8_sim_node = ftx8_sim.nodes.sim_node:main",
        "ftx8_bridge_node = ftx8_sim.nodes.bridge_node:main",
        "graph = ftx8_sim.nodes.graph:main",
        "foxglove_node = ftx8_sim.nodes.foxglove_node:main",
    ]},
)
