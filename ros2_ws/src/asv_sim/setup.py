from setuptools import find_packages, setup

package_name = "asv_sim"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="ASV maintainers",
    maintainer_email="asv-maintainers@example.com",
    description="ASV vessel simulator: asv_model stepped with disturbances, lockstep/real-time",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "simulator_node = asv_sim.simulator_node:main",
        ],
    },
)
