from glob import glob

from setuptools import find_packages, setup

package_name = "asv_model"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    # Configs live inside the python package, so they are found the same way in an editable
    # install (pip install -e) and a colcon install; they are also copied to share/<pkg>/config.
    package_data={package_name: ["config/*.yaml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", sorted(glob(package_name + "/config/*.yaml"))),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="ASV maintainers",
    maintainer_email="asv-maintainers@example.com",
    description="ASV domain model (ROS-free): vessel, scenario, dynamics, RL stage cost",
    license="Apache-2.0",
)
