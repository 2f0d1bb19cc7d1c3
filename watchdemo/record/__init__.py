"""record: the watch app's wire protocol, the recorder, session (MCAP) files and their summary."""
