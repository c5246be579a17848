"""ament_python package mpc3_differential."""
from setuptools import find_packages, setup

PACKAGE = "mpc3_differential"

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
    description="Three-Output Open Differential of the MPC-III and comparison drivetrains.",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={"console_scripts": ["differential_node = mpc3_differential.differential_node:main"]},
)
