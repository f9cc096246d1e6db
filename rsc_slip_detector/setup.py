from glob import glob

from setuptools import find_packages, setup

package_name = "rsc_slip_detector"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
        (f"share/{package_name}/models", sorted(glob("models/*.pt") + glob("models/*.json"))),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="RSC maintainers",
    maintainer_email="maintainers@rsc-robotics.org",
    description="Slip detection from PzE features and proprioception: streaming GRU classifier, classical baseline, training, bag replay.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "slip_detector = rsc_slip_detector.slip_detector_node:main",
        ],
        # Subcommands of ./rsc (rsc_bringup.cli discovers this group).
        "rsc.commands": [
            "bench.detector = rsc_slip_detector.cli:bench_detector",
            "replay = rsc_slip_detector.cli:replay",
        ],
    },
)
