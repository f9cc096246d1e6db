from setuptools import find_packages, setup

package_name = "rsc_controller"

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
    description="Internal-force controller: profile QP (proxsuite) in the grasp null space, slip-regulated intensity, torque command within actuator limits; uniform and off baselines.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "internal_force_controller = rsc_controller.internal_force_controller_node:main",
        ],
        # Subcommands of ./rsc (rsc_bringup.cli discovers this group).
        "rsc.commands": [
            "bench.grasp = rsc_controller.bench:main",
        ],
    },
)
