# Build in a colcon workspace (colcon build --packages-select armcomfort_msgs) so that
# `ros2 bag play` and `ros2 topic echo` know armcomfort's /arm/* messages.
cmake_minimum_required(VERSION 3.8)
project(armcomfort_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/JointAngles.msg"
  "msg/JointTorques.msg"
  "msg/Comfort.msg"
  "msg/Landmarks.msg"
  DEPENDENCIES std_msgs geometry_msgs
)

ament_package()
