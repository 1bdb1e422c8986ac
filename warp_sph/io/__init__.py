"""Writers for particle snapshots (VTK .vtp, .pvtp pieces), time series (.pvd) and the run directory.
Reading a whole run back as a time series is `warp_sph.read_run` (run_series.py): it needs the config
and scene layers, which sit above these writers."""
