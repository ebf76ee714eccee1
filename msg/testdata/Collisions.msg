# Test input of the generator (not part of the interface package): constants named like the
# RosMessage trait's constants must not collide with them.
std_msgs/Header header
float64[] values
string NAME="collides"
uint8 PACKAGE=7
float64 FIELDS=2.5
