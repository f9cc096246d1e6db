from setuptools import find_packages, setup

package_name = "rsc_sensing"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="RSC maintainers",
    maintainer_email="maintainers@rsc-robotics.org",
    description="PzE stream conditioning and spectral features; PzR contact estimation with forward kinematics.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "pze_stream = rsc_sensing.pze_stream_node:main",
            "contact_estimator = rsc_sensing.contact_estimator_node:main",
        ],
        # Subcommands of ./rsc (rsc_bringup.cli discovers this group).
        "rsc.commands": [
            "bench.contacts = rsc_sensing.contact_bench:main",
        ],
    },
)
