# Identical to octomap_msgs/Octomap (used when octomap_msgs is not installed).
std_msgs/Header header
bool binary
string id
float64 resolution
int8[] data
