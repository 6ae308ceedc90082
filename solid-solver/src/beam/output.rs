//! Histories and fields of a beam run, laid out as the continuum solid's
//! ([`crate::output`]): `points.csv` (`time`, then `<probe>_ux, _uy, _vx, _vy` per probe, so
//! `wave-analysis` reads it unchanged), `energy.csv` (`time,step,kinetic,strain,
//! external_work,total`), and `solid_<k>.vtu` + `solid.pvd`: the sheet drawn as one quad per
//! node interval between its bottom and top points (placed by the section rotation), with
//! displacement, velocity, rotation and the section resultants (axial force, shear force,
//! bending moment, interpolated to the nodes) as point data. Rows are flushed as written.
//! The files are [`crate::output::Output`]'s, the same writer as the continuum solid's; this
//! module gives it the beam's probes, energies and grid.

use super::model::{Beam, NDOF, State};
use crate::output::Recorded;
use crate::solver::Energies;
use ipc_schema::vtk::{CellType, Data, Grid};

pub use crate::output::{Output, OutputState};

impl Recorded for Beam {
    type State = State;
    fn probe_names(&self) -> Vec<String> {
        self.probes().iter().map(|p| p.name.clone()).collect()
    }
    fn probe_values(&self, state: &State) -> Vec<[f64; 4]> {
        Beam::probe_values(self, state)
    }
    fn energies(&mut self, state: &State) -> Energies {
        Beam::energies(self, state)
    }
    fn time_and_step(state: &State) -> (f64, usize) {
        (state.time, state.step)
    }
    fn vtu(&self, state: &State) -> String {
        vtu(self, state)
    }
}

fn vtu(beam: &Beam, state: &State) -> String {
    let nn = beam.n_nodes();
    let t = beam.config().thickness;
    // Points: bottom (η = −t/2) then top (η = +t/2) of each node.
    let mut pos = Vec::with_capacity(2 * nn);
    let mut disp = Vec::with_capacity(2 * nn);
    let mut vel = Vec::with_capacity(2 * nn);
    let mut rot = Vec::with_capacity(2 * nn);
    // Resultants at the nodes: element end and mid values (ξ = −1, 0, 1), averaged at shared
    // end nodes.
    let mut res = vec![[0.0f64; 3]; nn];
    let mut count = vec![0.0f64; nn];
    for e in 0..beam.config().elements {
        for (a, xi) in [-1.0, 0.0, 1.0].into_iter().enumerate() {
            let r = beam.resultants(&state.u, e, xi);
            let k = 2 * e + a;
            res[k][0] += r.axial;
            res[k][1] += r.shear;
            res[k][2] += r.moment;
            count[k] += 1.0;
        }
    }
    let mut fields = Vec::with_capacity(2 * nn);
    for i in 0..nn {
        for eta in [-0.5 * t, 0.5 * t] {
            let x = beam.node_reference(i);
            let d = &state.u[NDOF * i..NDOF * i + 3];
            let w = &state.v[NDOF * i..NDOF * i + 3];
            let (s, c) = d[2].sin_cos();
            pos.push([x[0], x[1] + eta]);
            disp.push([d[0] - eta * s, d[1] + eta * (c - 1.0)]);
            vel.push([w[0] - eta * w[2] * c, w[1] - eta * w[2] * s]);
            rot.push(d[2]);
            fields.push(res[i].map(|v| v / count[i]));
        }
    }
    let connectivity: Vec<usize> = (0..nn - 1)
        .flat_map(|i| [2 * i, 2 * i + 2, 2 * i + 3, 2 * i + 1])
        .collect();
    let resultant: Vec<Vec<f64>> = (0..3)
        .map(|k| fields.iter().map(|f| f[k]).collect())
        .collect();
    Grid::uniform(&pos, &connectivity, 4, CellType::Quad).vtu(
        &[
            Data::Vector("displacement", &disp),
            Data::Vector("velocity", &vel),
            Data::Scalar("rotation", &rot),
            Data::Scalar("axial_force", &resultant[0]),
            Data::Scalar("shear_force", &resultant[1]),
            Data::Scalar("bending_moment", &resultant[2]),
        ],
        &[],
    )
}
