# Solved landmark points (armcomfort's /arm/landmarks), in header.frame_id.
std_msgs/Header header
string[] name
# m
geometry_msgs/Point[] position
bool[] occluded
