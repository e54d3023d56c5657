from setuptools import find_packages, setup

package_name = "sim_bridge"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", ["config/sim_node.yaml"]),
        ("share/" + package_name + "/config/camera", ["config/camera/default.yaml",
                                                      "config/camera/example_16uc1_512x384.yaml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="bayesgrasp developers",
    maintainer_email="bayesgrasp@example.com",
    description="pybullet stand-in for the camera and arm of a bayesgrasp cell.",
    license="Apache-2.0",
    entry_points={"console_scripts": ["sim_node = sim_bridge.sim_node:main", "report = sim_bridge.report:main"]},
)
