//! Interface geometry that each participant sends once in its handshake.
//!
//! * Fluid: `points` are the mesh points on the ice patches (it receives displacement and
//!   velocity there); `segments` are its interface faces, two point indices each (it returns
//!   one force per face; the face centre is the midpoint of its two points).
//! * Solid: `points` are its boundary nodes on the interface patches (it returns displacement
//!   and velocity there and receives nodal forces); `segments` are its boundary edges, two
//!   indices for linear edges or three for quadratic ones (end, end, mid).

use serde::{Deserialize, Serialize};

/// Reference positions, boundary segments, outward normals and patch names of one side of
/// the fluid–solid interface. All vectors indexed by segment have `segments.len()` entries.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct InterfaceGeometry {
    /// Reference (initial) positions `[x, y]` in m, global axes.
    pub points: Vec<[f64; 2]>,
    /// Point indices of each boundary segment, in order along the boundary: 2 for a linear
    /// face/edge, 3 for a quadratic edge (end, end, mid).
    pub segments: Vec<Vec<u32>>,
    /// Outward unit normal `[n_x, n_y]` of each segment (pointing out of the participant's
    /// domain), reference configuration.
    pub normals: Vec<[f64; 2]>,
    /// Index into `patches` of each segment.
    pub segment_patch: Vec<u32>,
    /// Patch names: "top", "bottom", "left", "right", and for the fluid "barrier_left" /
    /// "barrier_right" if present.
    pub patches: Vec<String>,
}

impl InterfaceGeometry {
    /// Checks the internal consistency of the geometry; the message names the first offence.
    pub fn validate(&self) -> Result<(), String> {
        let ns = self.segments.len();
        if self.points.is_empty() {
            return Err("interface has no points".into());
        }
        if self.normals.len() != ns || self.segment_patch.len() != ns {
            return Err(format!(
                "interface has {ns} segments but {} normals and {} patch indices",
                self.normals.len(),
                self.segment_patch.len()
            ));
        }
        if let Some(p) = self
            .points
            .iter()
            .position(|p| !(p[0].is_finite() && p[1].is_finite()))
        {
            return Err(format!(
                "interface point {p} is not finite: {:?}",
                self.points[p]
            ));
        }
        for (s, seg) in self.segments.iter().enumerate() {
            if !(2..=3).contains(&seg.len()) {
                return Err(format!(
                    "segment {s} has {} points; allowed: 2 (linear) or 3 (quadratic)",
                    seg.len()
                ));
            }
            if let Some(&i) = seg.iter().find(|&&i| i as usize >= self.points.len()) {
                return Err(format!(
                    "segment {s} refers to point {i}, but there are {} points",
                    self.points.len()
                ));
            }
            let n = self.normals[s];
            let len = (n[0] * n[0] + n[1] * n[1]).sqrt();
            if !len.is_finite() || (len - 1.0).abs() > 1e-6 {
                return Err(format!("normal of segment {s} is not a unit vector: {n:?}"));
            }
            let patch = self.segment_patch[s];
            if patch as usize >= self.patches.len() {
                return Err(format!(
                    "segment {s} has patch index {patch}, but there are {} patches",
                    self.patches.len()
                ));
            }
        }
        Ok(())
    }

    /// Name of the patch of segment `s`, if both exist.
    pub fn patch_name(&self, s: usize) -> Option<&str> {
        let p = *self.segment_patch.get(s)? as usize;
        self.patches.get(p).map(String::as_str)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn line(n: usize) -> InterfaceGeometry {
        InterfaceGeometry {
            points: (0..n).map(|i| [i as f64, 0.0]).collect(),
            segments: (0..n - 1).map(|i| vec![i as u32, i as u32 + 1]).collect(),
            normals: vec![[0.0, 1.0]; n - 1],
            segment_patch: vec![0; n - 1],
            patches: vec!["top".into()],
        }
    }

    #[test]
    fn valid_line_passes_and_bad_ones_are_named() {
        let g = line(4);
        g.validate().unwrap();
        assert_eq!(g.patch_name(1), Some("top"));
        let mut bad = g.clone();
        bad.segments[1] = vec![1, 9];
        assert_eq!(
            bad.validate().unwrap_err(),
            "segment 1 refers to point 9, but there are 4 points"
        );
        let mut bad = g.clone();
        bad.normals[0] = [0.0, 2.0];
        assert!(bad.validate().unwrap_err().contains("not a unit vector"));
        let mut bad = g;
        bad.segment_patch.pop();
        assert!(
            bad.validate()
                .unwrap_err()
                .contains("3 segments but 3 normals and 2")
        );
    }
}
