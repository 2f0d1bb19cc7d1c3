"""pose stage of watchdemo."""
