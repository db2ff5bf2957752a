# Health of the policy node, published once per second and on every change.

std_msgs/Header header

# Model file and its format version.
string model
uint32 model_format_version

# True while the node publishes joint targets.
bool active

# Why the node is not active (empty when active), e.g. "/imu is 0.31 s old".
string inactive_reason

# Last inference time and 50 Hz period error [microseconds].
float64 inference_time_us
float64 period_error_us

# Age of each required input [s], matched by name.
string[] input_names
float64[] input_ages

# Counters since start.
uint64 steps
uint64 skipped_stale
uint64 malformed_messages
# Inferences whose actions had a NaN or infinite value: no target was
# published from them (the node stays silent and says why in inactive_reason).
uint64 nonfinite_actions
# Input messages decoded but refused: a missing joint, a non-finite value,
# a /cmd_vel outside the trained speed range (the log says which and why).
uint64 refused_messages
# Per subscription (every input, /cmd_vel and /course/goals included):
# samples that did not decode, and messages refused, by topic.
string[] counted_inputs
uint64[] input_malformed
uint64[] input_refused
# The control loop's thread: "SCHED_FIFO 50" on a real-time thread; on
# normal scheduling the log says why (the permission missing) and how to
# grant it. memory_locked: the process's memory is locked (mlockall).
string loop_scheduling
bool memory_locked
# The loop's largest wake-up lateness since the previous status [us], and
# deadlines skipped since start because a tick overran whole periods.
float64 period_error_max_us
uint64 deadlines_missed
