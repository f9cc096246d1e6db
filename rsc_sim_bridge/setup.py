from glob import glob

from setuptools import find_packages, setup

package_name = "rsc_sim_bridge"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
        (f"share/{package_name}/scenarios", sorted(glob(f"{package_name}/scenarios/*.yaml"))),
    ],
    package_data={package_name: ["scenarios/*.yaml"]},
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="RSC maintainers",
    maintainer_email="maintainers@rsc-robotics.org",
    description="PyBullet simulation of the RSC gripper and traction bench with hybrid PzE/PzR tactile synthesis, ground truth and MCAP recording.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "sim_bridge = rsc_sim_bridge.sim_bridge_node:main",
        ],
        # Subcommands of ./rsc (rsc_bringup.cli discovers this group).
        "rsc.commands": [
            "sim = rsc_sim_bridge.cli:sim",
            "bench.sim = rsc_sim_bridge.cli:bench",
        ],
    },
)
