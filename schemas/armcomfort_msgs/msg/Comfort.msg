# Joint comfort levels (armcomfort's /arm/comfort; SPEC section 5).
std_msgs/Header header
string[] name
# cl = 1 - dcl per joint
float64[] comfort
# dcl = |tau| / tau_max per joint
float64[] discomfort
# dcl* = max over joints
float64 arm_discomfort
string limiting_joint
# armcomfort flag bits (README, "What convert writes")
uint32 flags
