"""Online use: real laser logs replayed scan by scan through the planner (``rvp replay``)."""
