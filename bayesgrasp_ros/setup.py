from setuptools import find_packages, setup

package_name = "bayesgrasp_ros"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", ["config/infer_node.yaml", "config/planner_node.yaml",
                                               "config/segmentation_node.yaml"]),
        ("share/" + package_name + "/launch", ["launch/cell.launch.py"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="bayesgrasp developers",
    maintainer_email="bayesgrasp@example.com",
    description="ROS 2 adapters of bayesgrasp: conversions and the grasp-request client.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "request_grasp = bayesgrasp_ros.request_grasp:main",
            "infer_node = bayesgrasp_ros.infer_node:main",
            "bench_latency = bayesgrasp_ros.bench_latency:main",
            "segmentation_node = bayesgrasp_ros.segmentation_node:main",
            "record_bag = bayesgrasp_ros.bags:main_record",
            "play_bag = bayesgrasp_ros.bags:main_play",
            "planner_node = bayesgrasp_ros.planner_node:main",
            "cell = bayesgrasp_ros.cell:main",
        ],
    },
)
