use clap::Parser;

/// Two-phase (VOF) incompressible finite-volume numerical wave tank on a moving body-fitted mesh (library and participant executable).
#[derive(Parser)]
#[command(version)]
struct Cli {}

fn main() {
    ipc_schema::logging::init();
    let _cli = Cli::parse();
}
