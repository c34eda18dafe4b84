"""The ROS 2 package coopdiff_ros (ament_python), as colcon builds it.

The Python code is the package beside this file; the model library it uses,
coopdiff_core, comes from the project's pip install (the repository root's
pyproject.toml, which also installs this package for tools run outside ROS)."""

from glob import glob

from setuptools import setup

PACKAGE = "coopdiff_ros"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=[PACKAGE, f"{PACKAGE}.tools"],
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/launch", glob("launch/*.launch.py")),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="coopdiff-ros developers",
    maintainer_email="coopdiff@example.com",
    description="Anticipation of 3D human-object interaction (CoopDiff): the anticipator node and bag replay",
    license="Apache-2.0",
    entry_points={"console_scripts": [
        "anticipator = coopdiff_ros.anticipator:main",
        "replay = coopdiff_ros.replay:main",
        "evaluate_bag = coopdiff_ros.tools.evaluate_bag:main",
    ]},
)
