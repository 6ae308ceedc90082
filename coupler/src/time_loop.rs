//! The coupled time loop: serial implicit Dirichlet–Neumann iterations.
