use clap::Parser;

/// St. Venant-Kirchhoff total-Lagrangian solid solver for the floating ice sheet (library and participant executable).
#[derive(Parser)]
#[command(version)]
struct Cli {}

fn main() {
    ipc_schema::logging::init();
    let _cli = Cli::parse();
}
