use clap::Parser;

/// Coupler of the wave-ice co-simulation (Dirichlet-Neumann iterations, Aitken and IQN-ILS acceleration, non-conformal mapping) and the `fsi` supervisor.
#[derive(Parser)]
#[command(version)]
struct Cli {}

fn main() {
    ipc_schema::logging::init();
    let _cli = Cli::parse();
}
