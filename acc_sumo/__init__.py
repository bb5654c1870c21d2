"""acc_sumo."""
