from setuptools import find_packages, setup

package_name = "asv_recording"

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
    description="Episode recording of the ASV stack: MCAP writer and reader, recorder node",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "recorder_node = asv_recording.recorder_node:main",
        ],
    },
)
