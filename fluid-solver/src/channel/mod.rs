//! The Turek–Hron channel (Turek & Hron 2006) as a case: its solver on the cylinder-and-flag
//! mesh of [`crate::mesh::cylinder_flag`] (single phase, no gravity; the inlet, the outlet
//! at p = 0, no slip elsewhere), the ramped parabolic inflow, and the drag and lift on the
//! cylinder and the flag. The CFD cases' run and checks are
//! [`crate::verification::turek_hron`]'s; the coupled fluid of the FSI cases is
//! [`crate::coupling::channel`].

use crate::config::channel::ChannelConfig;
use crate::mesh::Mesh;
use crate::mesh::cylinder_flag::CylinderFlag;
use crate::solver::{PatchKind, Phases, Settings, Solver};

/// The inflow velocity of every inlet face at time `t`: the parabola's exact mean over the
/// face, times the ramp.
pub fn inflow(mesh: &Mesh, channel: &CylinderFlag, cfg: &ChannelConfig, t: f64) -> Vec<[f64; 2]> {
    let h = channel.height;
    let ramp = if cfg.ramp_time > 0.0 && t < cfg.ramp_time {
        0.5 * (1.0 - (std::f64::consts::PI * t / cfg.ramp_time).cos())
    } else {
        1.0
    };
    let Some(p) = mesh.patch("inlet") else {
        return Vec::new();
    };
    p.faces()
        .map(|f| {
            let [a, b] = mesh.faces[f];
            let (y0, y1) = (mesh.points[a][1], mesh.points[b][1]);
            // mean of y (H − y) over [y0, y1]
            let mean = h * 0.5 * (y0 + y1) - (y0 * y0 + y0 * y1 + y1 * y1) / 3.0;
            [1.5 * cfg.mean_velocity * mean / (0.25 * h * h) * ramp, 0.0]
        })
        .collect()
}

/// The solver of a channel case.
pub fn solver(cfg: &ChannelConfig) -> Result<(Solver, CylinderFlag), String> {
    let channel = CylinderFlag::benchmark(cfg.level);
    let mesh = channel.mesh()?;
    let kinds = mesh
        .patches
        .iter()
        .map(|p| match p.name.as_str() {
            "inlet" => PatchKind::Inlet { velocity: [0.0; 2] },
            "outlet" => PatchKind::Atmosphere,
            _ => PatchKind::Wall { velocity: [0.0; 2] },
        })
        .collect();
    let mu = cfg.density * cfg.viscosity;
    let settings = Settings {
        two_phase: false,
        phases: Phases {
            rho_water: cfg.density,
            mu_water: mu,
            rho_air: cfg.density,
            mu_air: mu,
        },
        gravity: [0.0, 0.0],
        convection: cfg.convection,
        time_scheme: cfg.time_scheme,
        p_tol: cfg.pressure_tolerance,
        non_orthogonal_correctors: Some(cfg.non_orthogonal_correctors),
        ..Settings::default()
    };
    Ok((Solver::new(mesh, kinds, settings), channel))
}

/// Drag and lift (N per m) on the cylinder and the flag.
pub fn drag_lift(s: &Solver) -> [f64; 2] {
    let mut out = [0.0; 2];
    for name in ["cylinder", "flag"] {
        let f = s.patch_force(name);
        for d in 0..2 {
            out[d] += f.pressure[d] + f.viscous[d];
        }
    }
    out
}
