from glob import glob

from setuptools import find_packages, setup

package_name = "rsc_bringup"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
        (f"share/{package_name}/graphs", glob("graphs/*.yaml")),
        (f"share/{package_name}/launch", glob("launch/*.launch.py") + glob("launch/*.launch.xml")),
        (f"share/{package_name}/foxglove", glob("foxglove/*.json")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="RSC maintainers",
    maintainer_email="maintainers@rsc-robotics.org",
    description="Graph configurations, the graph runner and the rsc command line.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "latency_emulator = rsc_bringup.latency_emulator_node:main",
            "grasp_viz = rsc_bringup.grasp_viz_node:main",
        ],
        # Subcommands of ./rsc (rsc_bringup.cli discovers this group).
        "rsc.commands": [
            "run = rsc_bringup.commands:run",
            "nodes = rsc_bringup.commands:nodes",
            "graph.list = rsc_bringup.graph_cli:list_graphs",
            "graph.show = rsc_bringup.graph_cli:show",
            "graph.run = rsc_bringup.graph_cli:run",
            "bench.graph = rsc_bringup.bench_graph:main",
            "bench.spin = rsc_bringup.bench_spin:main",
            "bench.log = rsc_bringup.bench_log:main",
            "bench.nodes = rsc_bringup.bench_nodes:main",
        ],
    },
)
