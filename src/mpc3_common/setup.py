"""ament_python package mpc3_common; it also installs the repository's config/ tree into share/mpc3_common/config."""
import os
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "mpc3_common"
HERE = os.path.dirname(os.path.abspath(__file__))
CONFIG = os.path.relpath(os.path.join(HERE, "..", "..", "config"), HERE)


def config_data_files():
    """Mirror config/ (robot, networks, scenarios, params, the DDS profile) into share/mpc3_common/config."""
    entries = {}
    paths = [p for ext in ("yaml", "xml") for p in glob(os.path.join(CONFIG, "**", f"*.{ext}"), recursive=True)]
    for path in sorted(paths):
        sub = os.path.relpath(os.path.dirname(path), CONFIG)
        target = os.path.normpath(os.path.join("share", PACKAGE, "config", sub))
        entries.setdefault(target, []).append(path)
    return sorted(entries.items())


setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
        *config_data_files(),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="mpc3 developers",
    maintainer_email="mpc3-dev@example.com",
    description="The pure shared core of mpc3: config, geometry, kinematics, parameter specs, interfaces.",
    license="Apache-2.0",
    tests_require=["pytest"],
)
