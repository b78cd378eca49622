# Measured ground reaction force at each contact, world frame.

std_msgs/Header header
string[] contact_names
geometry_msgs/Vector3[] forces
bool[] in_contact
