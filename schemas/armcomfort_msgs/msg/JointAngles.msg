# Joint angles of the solved arm, one entry per model joint (armcomfort's /arm/joint_angles).
std_msgs/Header header
string[] name
# rad
float64[] angle
# rad/s
float64[] velocity
# rad/s^2
float64[] acceleration
