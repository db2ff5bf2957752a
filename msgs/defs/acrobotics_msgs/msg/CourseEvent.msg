# Something that happened during a course run (start, gate, obstacle, trip, end).

uint8 START=0
uint8 GATE_PASSED=1
uint8 OBSTACLE_COMPLETED=2
uint8 OBSTACLE_FAILED=3
uint8 TRIP=4
uint8 FINISH=5
uint8 TIMEOUT=6
# The run stopped unscored: its inputs went away (the sim died or was
# stopped), or the course node was interrupted. Not a fall.
uint8 ABORTED=7

std_msgs/Header header

# One of the constants above.
uint8 kind

# Index of the run within an evaluation (0 for a single run).
uint32 run_index

# Obstacle the event belongs to (empty when none).
string obstacle

# Index of the gate within the course (for GATE_PASSED), else 0.
uint32 gate_index

# Seconds since the run started.
float64 run_time

# Base position when the event happened, in the course frame.
geometry_msgs/Point position

# Human-readable detail, e.g. which body touched the ground.
string detail
