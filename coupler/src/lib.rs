//! Coupler of the wave–ice co-simulation (paper section 2.5) and the `fsi` supervisor.
