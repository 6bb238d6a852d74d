//! Triangle-mesh export (PLY) of the analytic geometry.
