# Inverse-dynamics joint torques and the strength model's capacity (armcomfort's /arm/joint_torques).
std_msgs/Header header
string[] name
# N m
float64[] torque
# tau_max, N m
float64[] max_torque
