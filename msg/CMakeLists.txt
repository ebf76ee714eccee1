cmake_minimum_required(VERSION 3.8)
project(formation_msgs)

# The ROS 2 interface package. The Rust crate in this same directory (Cargo.toml,
# build.rs, src/) generates its types from these very .msg files at build time.
find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/AgentState.msg"
  "msg/ControlInput.msg"
  "msg/NeighborSet.msg"
  "msg/Certificate.msg"
  "msg/GraphState.msg"
  "msg/RunStatus.msg"
  "msg/RecorderProgress.msg"
  "msg/RobustMargin.msg"
  DEPENDENCIES builtin_interfaces std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
