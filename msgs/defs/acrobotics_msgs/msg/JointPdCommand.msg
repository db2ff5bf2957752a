# Per-joint PD command, the shape shared by Unitree's MotorCmd, rl_sar's
# RobotCommand and legged_control's hybrid joint interface. The robot applies
#   tau = kp * (position - q) + kd * (velocity - dq) + effort
# per joint; kp = 0 with kd > 0 is damping. Arrays are in `name` order.

std_msgs/Header header
string[] name
float64[] position
float64[] velocity
float64[] kp
float64[] kd
float64[] effort
