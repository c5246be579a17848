"""ament_python package mpc3_monitor."""
from setuptools import find_packages, setup

PACKAGE = "mpc3_monitor"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="mpc3 developers",
    maintainer_email="mpc3-dev@example.com",
    description="Slip and drag metrics, rosbag2 recording and bag analysis for the MPC-III.",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "monitor_node = mpc3_monitor.monitor_node:main",
            "analyze = mpc3_monitor.analyze:main",
            "repair = mpc3_monitor.repair:main",
        ]
    },
)
