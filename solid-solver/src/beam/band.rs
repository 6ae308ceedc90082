//! A banded matrix with LU factorization by partial pivoting (LAPACK `gbtrf`/`gbtrs` style),
//! for the beam's Newton and mass matrices: 3 DOFs per node and quadratic elements give a
//! half-bandwidth of 8, so a step costs O(n b²) whatever the number of elements.
//!
//! Entry (i, j) is stored for j − i in [−b, 2b]: the band itself plus the b superdiagonals
//! that row exchanges can fill.

/// Square band matrix of half-bandwidth `b`, factorized in place.
#[derive(Debug, Clone)]
pub struct Band {
    n: usize,
    b: usize,
    data: Vec<f64>,
    pivots: Vec<usize>,
    factorized: bool,
}

impl Band {
    /// A zero matrix of size `n` with half-bandwidth `b`.
    pub fn new(n: usize, b: usize) -> Band {
        Band {
            n,
            b,
            data: vec![0.0; n * (3 * b + 1)],
            pivots: vec![0; n],
            factorized: false,
        }
    }

    /// Order of the matrix (number of rows and of columns).
    pub fn n(&self) -> usize {
        self.n
    }

    fn at(&self, i: usize, j: usize) -> usize {
        i * (3 * self.b + 1) + (j + self.b - i)
    }

    /// Zeroes every entry (and forgets a factorization).
    pub fn clear(&mut self) {
        self.data.iter_mut().for_each(|v| *v = 0.0);
        self.factorized = false;
    }

    /// Entry (i, j); zero outside the band. Meaningless after [`Band::factorize`].
    pub fn get(&self, i: usize, j: usize) -> f64 {
        if j + self.b < i || j > i + self.b {
            0.0
        } else {
            self.data[self.at(i, j)]
        }
    }

    /// Adds `v` to entry (i, j), which must lie in the band.
    pub fn add(&mut self, i: usize, j: usize, v: f64) {
        debug_assert!(
            j + self.b >= i && j <= i + self.b,
            "({i}, {j}) outside the band"
        );
        let k = self.at(i, j);
        self.data[k] += v;
    }

    /// Row and column `d` become zero with a unit diagonal (a held DOF).
    pub fn hold(&mut self, d: usize) {
        let lo = d.saturating_sub(self.b);
        let hi = (d + self.b + 1).min(self.n);
        for j in lo..hi {
            let (r, c) = (self.at(d, j), self.at(j, d));
            self.data[r] = 0.0;
            self.data[c] = 0.0;
        }
        let k = self.at(d, d);
        self.data[k] = 1.0;
    }

    /// y = A x (before factorization).
    pub fn mul(&self, x: &[f64], y: &mut [f64]) {
        for i in 0..self.n {
            let lo = i.saturating_sub(self.b);
            let hi = (i + self.b + 1).min(self.n);
            y[i] = (lo..hi).map(|j| self.data[self.at(i, j)] * x[j]).sum();
        }
    }

    /// LU with partial pivoting, in place. Fails on a (numerically) singular matrix.
    pub fn factorize(&mut self) -> Result<(), String> {
        let (n, b) = (self.n, self.b);
        let scale = self.data.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for k in 0..n {
            let last_row = (k + b + 1).min(n);
            let last_col = (k + 2 * b + 1).min(n);
            let mut p = k;
            let mut best = self.data[self.at(k, k)].abs();
            for i in k + 1..last_row {
                let v = self.data[self.at(i, k)].abs();
                if v > best {
                    best = v;
                    p = i;
                }
            }
            if best.is_nan() || best <= 1e-14 * scale {
                return Err(format!(
                    "singular matrix: pivot {best:.3e} in column {k} (largest entry {scale:.3e})"
                ));
            }
            self.pivots[k] = p;
            if p != k {
                for j in k..last_col {
                    let (a, c) = (self.at(k, j), self.at(p, j));
                    self.data.swap(a, c);
                }
            }
            let pivot = self.data[self.at(k, k)];
            for i in k + 1..last_row {
                let ik = self.at(i, k);
                let l = self.data[ik] / pivot;
                self.data[ik] = l;
                if l != 0.0 {
                    for j in k + 1..last_col {
                        let kj = self.data[self.at(k, j)];
                        let ij = self.at(i, j);
                        self.data[ij] -= l * kj;
                    }
                }
            }
        }
        self.factorized = true;
        Ok(())
    }

    /// Solves A x = rhs in place with the factorization.
    pub fn solve(&self, x: &mut [f64]) {
        assert!(self.factorized, "Band::solve before factorize");
        let (n, b) = (self.n, self.b);
        for k in 0..n {
            let p = self.pivots[k];
            if p != k {
                x.swap(k, p);
            }
            let xk = x[k];
            for i in k + 1..(k + b + 1).min(n) {
                x[i] -= self.data[self.at(i, k)] * xk;
            }
        }
        for k in (0..n).rev() {
            let mut s = x[k];
            for j in k + 1..(k + 2 * b + 1).min(n) {
                s -= self.data[self.at(k, j)] * x[j];
            }
            x[k] = s / self.data[self.at(k, k)];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A non-symmetric band system that needs row exchanges (zero diagonal) is solved to
    /// round-off, checked against the matrix-vector product.
    #[test]
    fn solves_with_pivoting() {
        let (n, b) = (23, 3);
        let mut a = Band::new(n, b);
        for i in 0..n {
            for j in i.saturating_sub(b)..(i + b + 1).min(n) {
                let v = if i == j {
                    if i % 4 == 0 { 0.0 } else { 2.0 }
                } else {
                    ((i * 7 + j * 3) as f64 * 0.37).sin()
                };
                a.add(i, j, v);
            }
        }
        let x: Vec<f64> = (0..n).map(|i| (i as f64 * 0.3).cos()).collect();
        let mut rhs = vec![0.0; n];
        a.mul(&x, &mut rhs);
        let mut sol = rhs.clone();
        a.factorize().unwrap();
        a.solve(&mut sol);
        for i in 0..n {
            assert!((sol[i] - x[i]).abs() < 1e-11, "{i}: {} vs {}", sol[i], x[i]);
        }
    }

    #[test]
    fn singular_is_an_error() {
        let mut a = Band::new(4, 1);
        a.add(0, 0, 1.0);
        a.add(1, 1, 1.0);
        a.add(3, 3, 1.0);
        assert!(a.factorize().unwrap_err().contains("column 2"));
    }
}
