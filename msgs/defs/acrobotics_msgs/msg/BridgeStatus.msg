# State of the robot bridge's safety layer, published every cycle it changes
# and at 10 Hz otherwise.

uint8 DISARMED=0
uint8 SOFT_START=1
uint8 RUNNING=2
uint8 FAULT=3

std_msgs/Header header

# One of the constants above.
uint8 state

# Human-readable state name (DISARMED, SOFT_START, RUNNING, FAULT).
string state_name

# Why the last transition happened, e.g. "watchdog: policy command 0.12 s old".
string reason

# True once an e-stop was received; cleared only by an explicit re-arm.
bool estop_latched

# Soft start progress from 0 to 1.
float64 soft_start_progress

# Counters since start.
uint64 commands_forwarded
uint64 targets_clipped
uint64 faults
# Damping pose values the safety gate replaced (non-finite readings) or
# clamped into the joint limits before they were sent.
uint64 damping_values_gated
# Robot state and policy target messages refused as malformed (see the log).
uint64 state_messages_refused
uint64 target_messages_refused
# The control loop's thread: "SCHED_FIFO 50" on a real-time thread; on
# normal scheduling the log says why (the permission missing) and how to
# grant it. memory_locked: the process's memory is locked (mlockall).
string loop_scheduling
bool memory_locked
# The loop's largest wake-up lateness since the previous status [us], and
# deadlines skipped since start because a tick overran whole periods.
float64 period_error_max_us
uint64 deadlines_missed
