cmake_minimum_required(VERSION 3.8)
project(agro_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/WheelCommand.msg"
  "msg/SteeringCommand.msg"
  "msg/Mode.msg"
  "msg/AttitudeControllerState.msg"
  "msg/Touchdown.msg"
  "msg/ModeSetpoint.msg"
  "msg/ModeDetection.msg"
  "srv/SignedArm.srv"
  DEPENDENCIES std_msgs geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
