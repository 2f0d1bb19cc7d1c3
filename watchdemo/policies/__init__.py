"""policies stage of watchdemo."""
