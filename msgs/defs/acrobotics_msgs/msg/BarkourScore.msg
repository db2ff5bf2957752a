# The result of one run of the adapted Barkour course.
# R = 1.0 - 0.01 * |t_run - t_expected| - 0.1 * penalties, 0 when not completed.

std_msgs/Header header

uint32 run_index
uint64 seed

# True when the robot crossed the finish within the time limit.
bool completed

# The Barkour score R.
float64 score

# Time to complete the course [s] (time of the run so far if not completed).
float64 run_time

# E(t_command) = course length / commanded speed [s].
float64 expected_time

# Commanded forward speed [m/s].
float64 commanded_speed

uint32 gates_passed
uint32 gates_total
uint32 obstacles_completed
uint32 obstacles_failed
uint32 trips

# Penalties counted in the score (trips + failed obstacles).
uint32 penalties

# The paper's torque metric: mean over the run of the sum over joints of
# the squared joint torques [N^2 m^2].
float64 mean_torque_squared

# Length of the base trajectory [m].
float64 trajectory_length

# Per obstacle, in course order: its name and the fraction of its gates passed.
string[] obstacle_names
float64[] obstacle_progress
