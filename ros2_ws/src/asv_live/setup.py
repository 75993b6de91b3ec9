from glob import glob

from setuptools import find_packages, setup

package_name = "asv_live"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    # The layout lives inside the python package, so it is found the same way in an editable
    # install (pip install -e) and a colcon install; it is also copied to share/<pkg>/layouts.
    package_data={package_name: ["layouts/*.json"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/layouts", sorted(glob(package_name + "/layouts/*.json"))),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="ASV maintainers",
    maintainer_email="asv-maintainers@example.com",
    description="Live view of the ASV stack: a Foxglove WebSocket bridge and a Foxglove layout",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "foxglove_bridge = asv_live.bridge_node:main",
        ],
    },
)
