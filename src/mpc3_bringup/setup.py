"""ament_python package mpc3_bringup: the scenario runner, the sweep and the launch files."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "mpc3_bringup"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
        ("share/" + PACKAGE + "/launch", sorted(glob("launch/*.launch.py"))),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="mpc3 developers",
    maintainer_email="mpc3-dev@example.com",
    description="Scenario runner, sweep and launch files of the mpc3 suite.",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "scenario = mpc3_bringup.scenario:main",
            "sweep = mpc3_bringup.sweep:main",
        ]
    },
)
