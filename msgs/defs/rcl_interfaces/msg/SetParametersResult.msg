# A true value of the same index indicates that the parameter was set
# successfully. A false value indicates the change was rejected.
bool successful

# Reason why the setting was a failure. On success, the contents of this field
# are undefined.  This should only be used for logging and user interfaces.
string reason
