from glob import glob

from setuptools import find_packages, setup

package_name = "flexmove_ros"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={package_name: ["nodes/fastdds.xml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
        ("share/" + package_name + "/launch", glob("launch/*.launch.py")),
    ],
    python_requires=">=3.10",
    install_requires=[
        # ROS 2 Jazzy from PyPI, so that no ROS installation is needed; a colcon build against an
        # installed ROS 2 does not install these (colcon reads package.xml for dependencies)
        "ros-jazzy-rclpy[fastrtps]",
        "ros-jazzy-common-interfaces",
        "setuptools",
        "numpy",
        "scipy",
        "ruckig",
        "PyYAML",
        "matplotlib",
        "rosbags",
        "mcap",  # the MCAP project's reader: every bag is read back by it as well as by rosbags
    ],
    extras_require={
        "test": [
            "pytest",
            "pytest-timeout",
            "hypothesis",  # property tests (test_properties)
            "pytest-xdist",  # the suite runs on two workers (each ROS test claims a domain of its own)
            "ruff==0.17.7",  # lint and format (pyproject.toml), run by make test; pinned: its defaults move
            "mcap-ros2-support",
            "colcon-core",
            "colcon-ros",
            "colcon-python-setup-py",
            "colcon-package-selection",
            "colcon-test-result",
            "colcon-bash",
            "colcon-library-path",
            "ros-jazzy-ament-package",
        ],
    },
    zip_safe=True,
    maintainer="flexmove_ros maintainers",
    maintainer_email="maintainers@flexmove.example.org",
    description="Oscillation-free moves of flexible objects carried by an Orthoglide robot",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "flexmove = flexmove_ros.tools.cli:main",
            "planner = flexmove_ros.nodes.planner.node:main",
            "accelerometer = flexmove_ros.nodes.accelerometer.node:main",
            "monitor = flexmove_ros.nodes.monitor.node:main",
            "recorder = flexmove_ros.nodes.recorder:main",
        ],
    },
)
