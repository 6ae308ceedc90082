use clap::Parser;

/// Wave-gauge analysis (energy, R, T, incident/reflected separation, overwash, vibration amplitude) and linear hydroelastic thin-plate theory.
#[derive(Parser)]
#[command(version)]
struct Cli {}

fn main() {
    ipc_schema::logging::init();
    let _cli = Cli::parse();
}
