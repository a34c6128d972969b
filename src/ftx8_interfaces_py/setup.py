"""ament_python package ftx8_interfaces_py: builds with colcon on a ROS 2 Jazzy install and with pip."""
from setuptools import find_packages, setup

PACKAGE = "ftx8_interfaces_py"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
    ],
    # rclpy and the message packages come from ROS (apt on a full install, the pinned
    # ros-* wheels in requirements.txt here), so they are not listed as pip requirements.
    install_requires=["numpy", "pyyaml", "mcap", "mcap-ros2-support", "zstandard", "lz4"],
    zip_safe=True,
    maintainer="ftx8 developers",
    maintainer_email="ftx8@example.org",
    description=open("package.xml").read().split("<description>")[1].split("</description>")[0],
    license="Apache-2.0",
    entry_points={"console_scripts": [
        # NODE_ENTRY_POINTS (node executables, e.g. "name = ftx8_interfaces_py.nodes.module:main")
    ]},
)
