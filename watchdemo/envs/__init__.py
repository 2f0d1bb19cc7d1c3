"""envs stage of watchdemo."""
