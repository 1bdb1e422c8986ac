"""Writers for particle snapshots (VTK .vtp), time series (.pvd) and the run directory."""
