from glob import glob

from setuptools import find_packages, setup

package_name = "rsc_experiments"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
        (f"share/{package_name}/families", sorted(glob(f"{package_name}/families/*.yaml"))),
    ],
    package_data={package_name: ["families/*.yaml"]},
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="RSC maintainers",
    maintainer_email="maintainers@rsc-robotics.org",
    description="Training, evaluation and closed-loop experiment harnesses on the simulator (not needed on a robot).",
    license="Apache-2.0",
    entry_points={
        # Subcommands of ./rsc (rsc_bringup.cli discovers this group).
        "rsc.commands": [
            "train-detector = rsc_experiments.detector_cli:train_detector",
            "tune-detector = rsc_experiments.detector_cli:tune_detector",
            "ensemble-detector = rsc_experiments.detector_cli:ensemble_detector",
            "eval.detector = rsc_experiments.detector_cli:eval_detector",
            "eval.tradeoff = rsc_experiments.detector_cli:eval_tradeoff",
            "eval.contacts = rsc_experiments.contact_eval:main",
            "eval.stress = rsc_experiments.stress:main",
            "experiment = rsc_experiments.experiment_cli:experiment",
            "demo = rsc_experiments.experiment_cli:demo",
        ],
    },
)
