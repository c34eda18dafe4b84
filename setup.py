"""colcon / ament_python entry: metadata and console scripts come from pyproject.toml;
this adds what ROS needs to find the package (ament index marker, package.xml)."""

from setuptools import setup

setup(
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/coopdiff_ros"]),
        ("share/coopdiff_ros", ["package.xml"]),
    ],
)
