"""ament_python package ftx8_control: builds with colcon on a ROS 2 Jazzy install and with pip."""
from setuptools import find_packages, setup

PACKAGE = "ftx8_control"
#: the repository's config/, relative to this file (installed as share/<package>/config)
CONFIG = "../../config/"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
        # the controller nodes' default config (ftx8_interfaces_py.config.default_config_dir)
        ("share/" + PACKAGE + "/config", [CONFIG + f for f in ("vehicle.yaml", "control.yaml", "reference.yaml")]),
    ],
    # rclpy and the message packages come from ROS (apt on a full install, the pinned
    # ros-* wheels in requirements.txt here), so they are not listed as pip requirements.
    install_requires=["ftx8_interfaces_py", "numpy", "scipy", "numba"],
    zip_safe=True,
    maintainer="ftx8 developers",
    maintainer_email="ftx8@example.org",
    description=open("package.xml").read().split("<description>")[1].split("</description>")[0],
    license="Apache-2.0",
    entry_points={"console_scripts": [
        # NODE_ENTRY_POINTS (node executables, e.g. "name = ftx8_control.nodes.module:main")
        "observer_node = ftx8_control.nodes.stages:main_observer",
        "admittance_node = ftx8_control.nodes.stages:main_admittance",
        "position_node = ftx8_control.nodes.stages:main_position",
        "attitude_node = ftx8_control.nodes.stages:main_attitude",
        "controllers_node = ftx8_control.nodes.stages:main_controllers",
        "bridge_template_node = ftx8_control.nodes.bridge_template:main",
    ]},
)
