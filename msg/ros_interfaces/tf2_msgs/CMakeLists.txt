cmake_minimum_required(VERSION 3.8)
project(tf2_msgs)

# The message of tf2_msgs 0.36.4 (ROS 2 Jazzy, ros2/geometry2) that the world publishes on
# /tf and /tf_static, for rclpy: no wheel of tf2_msgs exists, so launch_scripts/setup_venv.sh
# builds this into the venv as it builds formation_msgs. The upstream package also has
# TF2Error, FrameGraph and LookupTransform, which nothing here uses.
find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TFMessage.msg"
  DEPENDENCIES builtin_interfaces geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
