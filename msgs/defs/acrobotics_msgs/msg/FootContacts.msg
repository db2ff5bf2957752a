# Foot contact state of a legged robot, one entry per foot, matched by name.
# Published by the sim driver (or a state estimator) at the joint-state rate.

std_msgs/Header header

# Foot names, e.g. LF_FOOT, RF_FOOT, LH_FOOT, RH_FOOT.
string[] names

# True while the foot touches the ground.
bool[] in_contact

# Contact force along the contact normal [N] (0 when not in contact).
float64[] normal_force

# Names of other bodies touching the ground (a trip for the course score);
# the sim fills it, a real state estimator leaves it empty.
string[] body_contacts
