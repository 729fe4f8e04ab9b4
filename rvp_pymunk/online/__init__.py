"""Online use: a replanner at every control sample, a simulated vehicle driving through a
map (``rvp drive``), and real laser logs replayed scan by scan (``rvp replay``)."""
