from setuptools import find_packages, setup

package_name = "rsc_bag"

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
    description="rosbag2/MCAP bags without rosbag2_py: a crash-safe writer, readers and the recorder node.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "recorder = rsc_bag.recorder_node:main",
        ],
    },
)
