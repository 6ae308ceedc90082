//! The cases of the paper's Table 1 (`data/table1.csv`, copied from Huang, Ren & Thomas
//! 2019, "Fluid-structure interaction of a large ice sheet in waves", Table 1).

use crate::dispersion::Plate;
use crate::theory::PlateProblem;

/// Water density of the paper (section 2), kg/m³.
pub const RHO_WATER: f64 = 1000.0;
/// Gravitational acceleration of the paper (section 2), m/s².
pub const G: f64 = 9.81;

const TABLE1: &str = include_str!("../data/table1.csv");

/// One row of Table 1.
#[derive(Debug, Clone, PartialEq)]
pub struct PaperCase {
    /// Case number in Table 1 (1–19).
    pub number: usize,
    /// Wave period (s).
    pub period: f64,
    /// Wavelength stated in Table 1 (m).
    pub wavelength: f64,
    /// Wave height H (m).
    pub height: f64,
    /// Steepness k a stated in Table 1.
    pub ka: f64,
    /// Ice length L (m).
    pub length: f64,
    /// Ice thickness t (m).
    pub thickness: f64,
    /// Ice density (kg/m³).
    pub rho_ice: f64,
    /// Young's modulus (Pa).
    pub youngs_modulus: f64,
    /// Poisson's ratio.
    pub poisson: f64,
    /// Water depth (m).
    pub depth: f64,
    /// Edge barriers: "yes", "no" or "both" (with and without).
    pub edge_barriers: String,
}

impl PaperCase {
    /// `case01` … `case19`.
    pub fn name(&self) -> String {
        format!("case{:02}", self.number)
    }

    /// The linear plate problem of this case, with the paper's water density [`RHO_WATER`]
    /// and gravity [`G`].
    pub fn problem(&self) -> PlateProblem {
        PlateProblem {
            plate: Plate {
                youngs_modulus: self.youngs_modulus,
                poisson: self.poisson,
                density: self.rho_ice,
                thickness: self.thickness,
            },
            length: self.length,
            depth: self.depth,
            period: self.period,
            rho_w: RHO_WATER,
            g: G,
        }
    }
}

/// All 19 rows of Table 1.
pub fn table1() -> Vec<PaperCase> {
    let mut out = Vec::new();
    for line in TABLE1
        .lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with("case") && !l.trim().is_empty())
    {
        let f: Vec<&str> = line.split(',').collect();
        let num = |i: usize| f.get(i).and_then(|s| s.trim().parse::<f64>().ok());
        // The table is compiled in; a malformed row is a bug caught by the test below.
        if let (
            Some(n),
            Some(p),
            Some(w),
            Some(h),
            Some(ka),
            Some(l),
            Some(t),
            Some(ri),
            Some(e),
            Some(nu),
            Some(d),
            Some(b),
        ) = (
            num(0),
            num(1),
            num(2),
            num(3),
            num(4),
            num(5),
            num(6),
            num(7),
            num(8),
            num(9),
            num(10),
            f.get(11),
        ) {
            out.push(PaperCase {
                number: n as usize,
                period: p,
                wavelength: w,
                height: h,
                ka,
                length: l,
                thickness: t,
                rho_ice: ri,
                youngs_modulus: e,
                poisson: nu,
                depth: d,
                edge_barriers: b.trim().to_string(),
            });
        }
    }
    out
}

/// Table 1 case by number (1–19).
pub fn paper_case(number: usize) -> Result<PaperCase, String> {
    table1()
        .into_iter()
        .find(|c| c.number == number)
        .ok_or_else(|| format!("--paper-case {number}: Table 1 has cases 1 to 19"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table1_has_all_cases() {
        let t = table1();
        assert_eq!(t.len(), 19);
        assert_eq!(t[18].youngs_modulus, 870e6);
        assert_eq!(t[18].name(), "case19");
        assert_eq!(paper_case(10).unwrap().thickness, 0.02);
        assert_eq!(
            paper_case(20).unwrap_err(),
            "--paper-case 20: Table 1 has cases 1 to 19"
        );
    }

    #[test]
    fn table1_wavelengths_are_the_linear_open_water_ones() {
        // Table 1's λ agree with ω² = g k tanh(k h) to their 2–3 significant figures.
        for c in table1() {
            let l = crate::dispersion::open_water_wavelength(
                2.0 * std::f64::consts::PI / c.period,
                c.depth,
                G,
            );
            assert!(
                (l - c.wavelength).abs() < crate::cli::TABLE1_WAVELENGTH_TOLERANCE * c.wavelength,
                "{}: {l}",
                c.name()
            );
        }
    }
}
