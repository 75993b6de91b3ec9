from glob import glob

from setuptools import find_packages, setup

package_name = "asv_bringup"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    # Configs live inside the python package, so they are found the same way in an editable
    # install (pip install -e) and a colcon install; they are also copied to share/<pkg>/config.
    package_data={package_name: ["config/*.yaml", "config/presets/*.yaml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", sorted(glob(package_name + "/config/*.yaml"))),
        (
            "share/" + package_name + "/config/presets",
            sorted(glob(package_name + "/config/presets/*.yaml")),
        ),
        ("share/" + package_name + "/launch", sorted(glob("launch/*.launch.py"))),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="ASV maintainers",
    maintainer_email="asv-maintainers@example.com",
    description="Mission runner, replay and run report for the ASV stack",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "bring_up = asv_bringup.bring_up:main",
            "mission = asv_bringup.mission:main",
            "replay = asv_bringup.replay:main",
            "report = asv_bringup.report:main",
            "results = asv_bringup.results:main",
            "scene_figure = asv_bringup.scene_figure:main",
            "study = asv_bringup.study:main",
            "worker = asv_bringup.worker_process:main",
        ],
    },
)
