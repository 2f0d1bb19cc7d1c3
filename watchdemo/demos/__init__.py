"""demos stage of watchdemo."""
