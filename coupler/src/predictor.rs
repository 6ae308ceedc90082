//! Predictor of the first iterate of a time window: extrapolation of the converged interface
//! values of past time windows.

use ipc_schema::case::CaseError;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// `coupling.predictor` of a case file, e.g. `predictor = { type = "linear" }`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(
    tag = "type",
    rename_all = "kebab-case",
    deny_unknown_fields,
    from = "PredictorToml"
)]
pub enum PredictorConfig {
    /// `{ type = "none" }`: start from the last converged values.
    #[default]
    None,
    /// `{ type = "linear" }`: extrapolate the last two windows (2 xₙ − xₙ₋₁ for equal steps).
    Linear,
    /// `{ type = "quadratic" }`: extrapolate the last three (3 xₙ − 3 xₙ₋₁ + xₙ₋₂ for equal
    /// steps).
    Quadratic,
}

/// The TOML form of [`PredictorConfig`]: serde ignores unknown keys beside the tag of a unit
/// variant, so every variant has braces here.
#[derive(Deserialize)]
#[serde(tag = "type", rename_all = "kebab-case", deny_unknown_fields)]
enum PredictorToml {
    None {},
    Linear {},
    Quadratic {},
}

impl From<PredictorToml> for PredictorConfig {
    fn from(p: PredictorToml) -> Self {
        match p {
            PredictorToml::None {} => PredictorConfig::None,
            PredictorToml::Linear {} => PredictorConfig::Linear,
            PredictorToml::Quadratic {} => PredictorConfig::Quadratic,
        }
    }
}

impl PredictorConfig {
    /// Polynomial order of the extrapolation (0, 1, 2).
    pub fn order(self) -> usize {
        match self {
            PredictorConfig::None => 0,
            PredictorConfig::Linear => 1,
            PredictorConfig::Quadratic => 2,
        }
    }

    /// Nothing to check (kept for symmetry with the other sections).
    pub fn validate(&self) -> Result<(), CaseError> {
        Ok(())
    }
}

/// Lagrange extrapolation in time of converged interface values,
///
/// ```text
/// x_pred(t) = Σⱼ xⱼ Πₘ≠ⱼ (t − tₘ)/(tⱼ − tₘ)
/// ```
///
/// over the last p + 1 converged windows (p the order), so unequal time-window sizes are
/// handled. With fewer windows stored it falls back to the highest order they allow.
///
/// # Protocol
/// [`push_converged`](Self::push_converged) with the initial values at the start time, then
/// once per completed time window with its end time; [`predict`](Self::predict) at the end
/// time of the next window gives its first iterate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Predictor {
    order: usize,
    /// (time, values), newest first, at most order + 1.
    history: VecDeque<(f64, Vec<f64>)>,
}

impl Predictor {
    /// An empty predictor of the configured order.
    pub fn new(config: PredictorConfig) -> Self {
        Predictor {
            order: config.order(),
            history: VecDeque::new(),
        }
    }

    /// Records the converged values at `time` (the end of a time window). Entries at or after
    /// `time` are discarded first (a window repeated after a restore replaces its entry).
    pub fn push_converged(&mut self, time: f64, values: &[f64]) {
        while self.history.front().is_some_and(|(t, _)| *t >= time) {
            self.history.pop_front();
        }
        // a change of interface length starts the history afresh
        if self
            .history
            .front()
            .is_some_and(|(_, v)| v.len() != values.len())
        {
            self.history.clear();
        }
        self.history.push_front((time, values.to_vec()));
        self.history.truncate(self.order + 1);
    }

    /// First iterate of the window ending at `time`, or `None` before the first push.
    pub fn predict(&self, time: f64) -> Option<Vec<f64>> {
        let (_, newest) = self.history.front()?;
        let times: Vec<f64> = self.history.iter().map(|(t, _)| *t).collect();
        let mut out = vec![0.0; newest.len()];
        for (j, (tj, xj)) in self.history.iter().enumerate() {
            let weight: f64 = times
                .iter()
                .enumerate()
                .filter(|&(m, _)| m != j)
                .map(|(_, tm)| (time - tm) / (tj - tm))
                .product();
            for (o, x) in out.iter_mut().zip(xj) {
                *o += weight * x;
            }
        }
        Some(out)
    }

    /// Number of stored windows.
    pub fn stored(&self) -> usize {
        self.history.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    #[test]
    fn config_parses() {
        #[derive(Deserialize)]
        struct Coupling {
            predictor: PredictorConfig,
        }
        let read = |t: &str| {
            ipc_schema::case::required_section::<Coupling>(t, "coupling", Path::new("c.toml"))
                .map(|c| c.predictor)
        };
        assert_eq!(
            read("[coupling]\npredictor = { type = \"quadratic\" }").unwrap(),
            PredictorConfig::Quadratic
        );
        assert_eq!(
            read("[coupling]\npredictor = { type = \"none\" }").unwrap(),
            PredictorConfig::None
        );
        let msg = read("[coupling]\npredictor = { type = \"cubic\" }")
            .unwrap_err()
            .to_string();
        assert!(msg.contains("cubic"), "{msg}");
        let msg = read("[coupling]\npredictor = { type = \"linear\", order = 2 }")
            .unwrap_err()
            .to_string();
        assert!(msg.contains("unknown field `order`"), "{msg}");
    }

    /// Each order reproduces polynomials of its degree exactly, on unequal steps.
    #[test]
    fn extrapolation_is_exact_for_polynomials_of_its_order() {
        let f = |t: f64| [1.0 + 2.0 * t - 3.0 * t * t, -t * t];
        for (config, degree) in [
            (PredictorConfig::None, 0),
            (PredictorConfig::Linear, 1),
            (PredictorConfig::Quadratic, 2),
        ] {
            let g = |t: f64| {
                let v = f(t);
                match degree {
                    0 => [1.0, 0.0],
                    1 => [1.0 + 2.0 * t, -t],
                    _ => v,
                }
            };
            let mut p = Predictor::new(config);
            assert_eq!(p.predict(0.1), None);
            for t in [0.0, 0.1, 0.25, 0.3] {
                p.push_converged(t, &g(t));
            }
            assert_eq!(p.stored(), degree + 1);
            let x = p.predict(0.42).unwrap();
            let e = g(0.42);
            assert!(
                (x[0] - e[0]).abs() < 1e-13 && (x[1] - e[1]).abs() < 1e-13,
                "{config:?}"
            );
        }
    }

    #[test]
    fn equal_steps_give_the_textbook_weights_and_falls_back() {
        let mut p = Predictor::new(PredictorConfig::Quadratic);
        p.push_converged(0.0, &[1.0]);
        assert_eq!(p.predict(1.0), Some(vec![1.0]));
        p.push_converged(1.0, &[2.0]);
        assert_eq!(p.predict(2.0), Some(vec![3.0]));
        p.push_converged(2.0, &[7.0]);
        // 3·7 − 3·2 + 1
        assert_eq!(p.predict(3.0), Some(vec![16.0]));
        // repeating the window ending at 2.0 replaces its entry
        p.push_converged(2.0, &[4.0]);
        assert_eq!(p.stored(), 3);
        assert_eq!(p.predict(3.0), Some(vec![7.0]));
    }
}
