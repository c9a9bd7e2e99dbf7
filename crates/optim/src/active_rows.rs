//! The factorization of the active rows of [`crate::dual_active_set`] on the free coordinates
//! (those no active box side fixes): N_{F,A} = QR with Q (n × q, zero on the fixed
//! coordinates) orthonormal, kept with T = R⁻¹ (q × q; not triangular after box changes) in
//! the order of the active rows.
//!
//! Every change costs O(nq + q²) and keeps Q orthonormal by orthogonal or exactly
//! orthonormalizing transformations:
//! - a row joins: Q gains the unit part of its normal outside Q's span, T a column;
//! - a coordinate becomes fixed: Q loses that row (entries a); Q̃ = Q with row k zeroed has
//!   Q̃ᵀQ̃ = I − aaᵀ, so Q' = Q̃(I − aaᵀ)^{-1/2} = Q̃ + γ(Q̃a)aᵀ is orthonormal, with
//!   R' = (I − aaᵀ)^{1/2}R and T' = T(I + γaaᵀ), γ = 1/(√(1 − |a|²)(1 + √(1 − |a|²)));
//! - a coordinate becomes free: N' = [Q e_k][R; wᵀ] (w the rows' entries there); the unit y
//!   orthogonal to [R; wᵀ]'s columns is (−Tᵀw, 1)/‖·‖, and a Householder reflection H taking
//!   y to the last unit vector gives Q' = ([Q e_k]H) without its last column and T' the
//!   leading block of [T 0; −wᵀT 1]H;
//! - a row leaves (position a): the unit y along row a of T is orthogonal to R's other
//!   columns; H taking y to the last unit vector gives Q' = (QH) without its last column and
//!   T' = TH without row a and its last column.
//!
//! Q's orthonormality decays by rounding with the number of changes, so the factor is
//! recomputed from the rows (Gram–Schmidt, twice) every [`REFRESH`] changes.

use nalgebra::DMatrix;

use crate::dual_active_set::{DEPENDENCE_TOLERANCE, dot};

/// Changes between two recomputations of the factor from the rows.
const REFRESH: usize = 64;

/// Below this, 1 − |a|² (a: the row of Q of a coordinate being fixed) counts as singular:
/// fixing it would leave the rows dependent on the free coordinates; the factor is then
/// recomputed, which reports the dependence.
const FIX_TOLERANCE: f64 = 1e-10;

/// The factor (see the module documentation).
pub(crate) struct ActiveRows {
    n: usize,
    rows: Vec<usize>,
    /// Q, column-major n × q.
    q: Vec<f64>,
    /// T = R⁻¹, column-major with leading dimension n.
    t: Vec<f64>,
    /// R while the factor is recomputed (same layout).
    r: Vec<f64>,
    changes: usize,
    work: Vec<f64>,
    work_q: Vec<f64>,
    householder: Vec<f64>,
    /// A fixed coordinate's row of Q, or the rows' entries at a coordinate set free.
    spike: Vec<f64>,
}

impl ActiveRows {
    #[inline(always)]
    pub(crate) fn new(n: usize) -> Self {
        Self {
            n,
            rows: Vec::new(),
            q: Vec::with_capacity(n * n),
            t: vec![0.0; n * n],
            r: vec![0.0; n * n],
            changes: 0,
            work: vec![0.0; n],
            work_q: vec![0.0; n + 1],
            householder: vec![0.0; n + 1],
            spike: vec![0.0; n],
        }
    }

    /// The number of active rows.
    #[inline(always)]
    pub(crate) fn len(&self) -> usize {
        self.rows.len()
    }

    /// The position of active row `i` in the factor.
    #[inline(always)]
    pub(crate) fn position(&self, i: usize) -> usize {
        self.rows
            .iter()
            .position(|&a| a == i)
            .expect("an active row is in the factor")
    }

    /// For v (zero on the fixed coordinates): `outside` = v − QQᵀv, v's part outside the rows'
    /// span (two passes of Gram–Schmidt), `coefficients` = Qᵀv, `beta` = T Qᵀv (v's fit by
    /// the rows, N_{F,A}β = QQᵀv) and `fitted` = N_Aβ on every coordinate.
    #[inline(always)]
    pub(crate) fn fit(
        &self,
        normals: &DMatrix<f64>,
        v: &[f64],
        outside: &mut [f64],
        coefficients: &mut [f64],
        beta: &mut [f64],
        fitted: &mut [f64],
    ) {
        let n = self.n;
        let q = self.rows.len();
        outside.copy_from_slice(v);
        coefficients[..q].fill(0.0);
        for _ in 0..2 {
            for (a, ca) in coefficients[..q].iter_mut().enumerate() {
                let column = &self.q[a * n..(a + 1) * n];
                let c = dot(column, outside);
                *ca += c;
                for (o, qa) in outside.iter_mut().zip(column) {
                    *o -= c * qa;
                }
            }
        }
        for (r, b) in beta[..q].iter_mut().enumerate() {
            *b = (0..q).map(|c| self.t[c * n + r] * coefficients[c]).sum();
        }
        fitted.fill(0.0);
        for (a, &i) in self.rows.iter().enumerate() {
            let ba = beta[a];
            for (f, nk) in fitted.iter_mut().zip(normals.column(i).as_slice()) {
                *f += ba * nk;
            }
        }
    }

    /// Appends row `i`, whose normal on the free coordinates is Q`coefficients` + `norm`·`unit`
    /// (`unit` orthogonal to Q, of length one).
    #[inline(always)]
    pub(crate) fn append(
        &mut self,
        normals: &DMatrix<f64>,
        free: &[f64],
        i: usize,
        unit: &[f64],
        coefficients: &[f64],
        norm: f64,
    ) -> bool {
        let n = self.n;
        let q = self.rows.len();
        // T' = [T −Tc/ρ; 0 1/ρ].
        for r in 0..q {
            let s: f64 = (0..q).map(|c| self.t[c * n + r] * coefficients[c]).sum();
            self.work_q[r] = s;
        }
        for r in 0..q {
            self.t[q * n + r] = -self.work_q[r] / norm;
        }
        for c in 0..q {
            self.t[c * n + q] = 0.0;
        }
        self.t[q * n + q] = 1.0 / norm;
        self.q.extend_from_slice(unit);
        self.rows.push(i);
        self.changed(normals, free)
    }

    /// Coordinate k has become fixed (`free` already says so).
    #[inline(always)]
    pub(crate) fn fix(&mut self, normals: &DMatrix<f64>, free: &[f64], k: usize) -> bool {
        let (n, q) = (self.n, self.rows.len());
        // The buffers as separate borrows (a: the coordinate's row of Q, in `spike`).
        let Self {
            q: qm,
            t,
            work: g,
            work_q: ta,
            spike: a,
            ..
        } = self;
        let a = &mut a[..q];
        for (c, ac) in a.iter_mut().enumerate() {
            *ac = qm[c * n + k];
        }
        let a_sq: f64 = a.iter().map(|v| v * v).sum();
        if a_sq == 0.0 {
            return true;
        }
        let room = 1.0 - a_sq;
        if room.is_nan() || room <= FIX_TOLERANCE {
            return self.refactor(normals, free);
        }
        let root = room.sqrt();
        let gamma = 1.0 / (root * (1.0 + root));
        // g = Q̃a, then Q' = Q̃ + γgaᵀ.
        g.fill(0.0);
        for (c, ac) in a.iter().enumerate() {
            let column = &mut qm[c * n..(c + 1) * n];
            column[k] = 0.0;
            for (gk, qk) in g.iter_mut().zip(column.iter()) {
                *gk += ac * qk;
            }
        }
        for (c, ac) in a.iter().enumerate() {
            let scale = gamma * ac;
            for (qk, gk) in qm[c * n..(c + 1) * n].iter_mut().zip(g.iter()) {
                *qk += scale * gk;
            }
        }
        // T' = T + γ(Ta)aᵀ.
        for (r, tr) in ta[..q].iter_mut().enumerate() {
            *tr = (0..q).map(|c| t[c * n + r] * a[c]).sum();
        }
        for (c, ac) in a.iter().enumerate() {
            for (tcr, tr) in t[c * n..c * n + q].iter_mut().zip(&ta[..q]) {
                *tcr += gamma * tr * ac;
            }
        }
        self.changed(normals, free)
    }

    /// Coordinate k has become free (`free` already says so).
    #[inline(always)]
    pub(crate) fn release(&mut self, normals: &DMatrix<f64>, free: &[f64], k: usize) -> bool {
        let n = self.n;
        let q = self.rows.len();
        if q == 0 {
            return true;
        }
        let w = &mut self.spike[..q];
        for (wa, &i) in w.iter_mut().zip(&self.rows) {
            *wa = normals[(k, i)];
        }
        if w.iter().all(|&v| v == 0.0) {
            return true;
        }
        // y = (−Tᵀw, 1)/‖·‖.
        let y = &mut self.work_q;
        for (c, yc) in y[..q].iter_mut().enumerate() {
            *yc = -self.t[c * n..c * n + q]
                .iter()
                .zip(&self.spike[..q])
                .map(|(t, w)| t * w)
                .sum::<f64>();
        }
        y[q] = 1.0;
        if !self.reflector(q + 1) {
            return self.refactor(normals, free);
        }
        // Q' = ([Q e_k]H)[:, :q] = ([Q e_k] − 2([Q e_k]h)hᵀ)[:, :q].
        let h = &self.householder[..=q];
        let g = &mut self.work;
        g.fill(0.0);
        for (c, hc) in h[..q].iter().enumerate() {
            for (gk, qk) in g.iter_mut().zip(&self.q[c * n..(c + 1) * n]) {
                *gk += hc * qk;
            }
        }
        g[k] += h[q];
        for (c, hc) in h[..q].iter().enumerate() {
            let scale = 2.0 * hc;
            for (qk, gk) in self.q[c * n..(c + 1) * n].iter_mut().zip(g.iter()) {
                *qk -= scale * gk;
            }
        }
        // T' = ([T 0; −wᵀT 1]H)[:q, :q] = (A⁻¹ − 2(A⁻¹h)hᵀ)[:q, :q]; (A⁻¹h)_r = (Th_{:q})_r for
        // r < q.
        for r in 0..q {
            self.work_q[r] = (0..q).map(|c| self.t[c * n + r] * h[c]).sum();
        }
        for (c, hc) in h[..q].iter().enumerate() {
            let scale = 2.0 * hc;
            for (t, g) in self.t[c * n..c * n + q].iter_mut().zip(&self.work_q[..q]) {
                *t -= scale * g;
            }
        }
        self.changed(normals, free)
    }

    /// Drops row `i`.
    #[inline(always)]
    pub(crate) fn remove(&mut self, normals: &DMatrix<f64>, free: &[f64], i: usize) -> bool {
        let n = self.n;
        let q = self.rows.len();
        let a = self.position(i);
        // y along row a of T.
        for c in 0..q {
            self.work_q[c] = self.t[c * n + a];
        }
        self.rows.remove(a);
        if !self.reflector(q) {
            return self.refactor(normals, free);
        }
        let h = &self.householder[..q];
        // Q' = (QH)[:, :q−1].
        let g = &mut self.work;
        g.fill(0.0);
        for (c, hc) in h.iter().enumerate() {
            for (gk, qk) in g.iter_mut().zip(&self.q[c * n..(c + 1) * n]) {
                *gk += hc * qk;
            }
        }
        for (c, hc) in h[..q - 1].iter().enumerate() {
            let scale = 2.0 * hc;
            for (qk, gk) in self.q[c * n..(c + 1) * n].iter_mut().zip(g.iter()) {
                *qk -= scale * gk;
            }
        }
        self.q.truncate((q - 1) * n);
        // T' = (TH) without row a and column q − 1.
        for r in 0..q {
            self.work_q[r] = (0..q).map(|c| self.t[c * n + r] * h[c]).sum();
        }
        for (c, hc) in h[..q - 1].iter().enumerate() {
            let scale = 2.0 * hc;
            for (t, g) in self.t[c * n..c * n + q].iter_mut().zip(&self.work_q[..q]) {
                *t -= scale * g;
            }
            self.t.copy_within(c * n + a + 1..c * n + q, c * n + a);
        }
        self.changed(normals, free)
    }

    /// From y = `work_q[..len]` (not normalized), the unit h with H = I − 2hhᵀ taking y's
    /// direction to ± the last unit vector, into `householder`; false where y is zero.
    #[inline(always)]
    fn reflector(&mut self, len: usize) -> bool {
        let y = &self.work_q[..len];
        let norm = y.iter().map(|v| v * v).sum::<f64>().sqrt();
        if !(norm > 0.0 && norm.is_finite()) {
            return false;
        }
        let last = y[len - 1] / norm;
        let sign = if last >= 0.0 { 1.0 } else { -1.0 };
        let h = &mut self.householder[..len];
        for (hc, yc) in h.iter_mut().zip(y) {
            *hc = yc / norm;
        }
        // h = y + sign·e_last (no cancellation), then normalized.
        h[len - 1] += sign;
        let h_norm = h.iter().map(|v| v * v).sum::<f64>().sqrt();
        for hc in h.iter_mut() {
            *hc /= h_norm;
        }
        true
    }

    /// Counts a change; every [`REFRESH`] changes the factor is recomputed from the rows.
    #[inline(always)]
    fn changed(&mut self, normals: &DMatrix<f64>, free: &[f64]) -> bool {
        self.changes += 1;
        if self.changes.is_multiple_of(REFRESH) {
            return self.refactor(normals, free);
        }
        true
    }

    /// Factors the rows afresh on the free coordinates (`free`: 1 free, 0 fixed) by
    /// Gram–Schmidt with a second pass, and inverts R; false where a row has no part left
    /// outside the others' span (by [`DEPENDENCE_TOLERANCE`] relative to its length).
    #[inline(always)]
    pub(crate) fn refactor(&mut self, normals: &DMatrix<f64>, free: &[f64]) -> bool {
        let n = self.n;
        let q = self.rows.len();
        self.q.clear();
        // R (upper triangular), then T = R⁻¹.
        for (b, &i) in self.rows.iter().enumerate() {
            for ((s, a), f) in self.work.iter_mut().zip(normals.column(i).as_slice()).zip(free) {
                *s = a * f;
            }
            let scale = self.work.iter().map(|v| v * v).sum::<f64>().sqrt();
            let column = &mut self.r[b * n..b * n + q];
            column.fill(0.0);
            for _ in 0..2 {
                for (a, ra) in column[..b].iter_mut().enumerate() {
                    let qa = &self.q[a * n..(a + 1) * n];
                    let c = dot(qa, &self.work);
                    *ra += c;
                    for (s, qk) in self.work.iter_mut().zip(qa) {
                        *s -= c * qk;
                    }
                }
            }
            let norm = self.work.iter().map(|v| v * v).sum::<f64>().sqrt();
            if norm.is_nan() || norm <= DEPENDENCE_TOLERANCE * scale {
                return false;
            }
            column[b] = norm;
            for s in self.work.iter_mut() {
                *s /= norm;
            }
            self.q.extend_from_slice(&self.work);
        }
        // Column c of T solves R x = e_c (x_r = 0 for r > c).
        for c in 0..q {
            let column = &mut self.t[c * n..c * n + q];
            column.fill(0.0);
            column[c] = 1.0 / self.r[c * n + c];
            for r in (0..c).rev() {
                let s: f64 = (r + 1..=c).map(|j| self.r[j * n + r] * column[j]).sum();
                column[r] = -s / self.r[r * n + r];
            }
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_rng::Rng;

    /// |QᵀQ − I|∞ and |N_{F,A}T − Q|∞ (N = QR, so NT = Q), and Q's largest entry on a fixed
    /// coordinate.
    fn errors(f: &ActiveRows, normals: &DMatrix<f64>, free: &[f64]) -> (f64, f64, f64) {
        let n = f.n;
        let q = f.len();
        let mut orth = 0.0f64;
        for a in 0..q {
            for b in 0..q {
                let d = dot(&f.q[a * n..(a + 1) * n], &f.q[b * n..(b + 1) * n]);
                orth = orth.max((d - if a == b { 1.0 } else { 0.0 }).abs());
            }
        }
        let mut fit = 0.0f64;
        let mut fixed = 0.0f64;
        for c in 0..q {
            for k in 0..n {
                let v: f64 = (0..q).map(|a| normals[(k, f.rows[a])] * free[k] * f.t[c * n + a]).sum();
                fit = fit.max((v - f.q[c * n + k]).abs());
                if free[k] == 0.0 {
                    fixed = fixed.max(f.q[c * n + k].abs());
                }
            }
        }
        (orth, fit, fixed)
    }

    #[test]
    fn every_change_keeps_q_orthonormal_and_the_rows_equal_to_qr() {
        let mut rng = Rng(0x5851_f42d_4c95_7f2d);
        let (n, m) = (24, 12);
        let normals = DMatrix::from_fn(n, m, |_, _| rng.symmetric());
        let mut free = vec![1.0; n];
        let mut f = ActiveRows::new(n);
        let (mut outside, mut coefficients, mut beta, mut fitted) =
            (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let mut kinds = [0usize; 4];
        // 300 random changes: more than REFRESH, so the updates run long between refreshes.
        for step in 0..300 {
            let fixed_count = free.iter().filter(|&&v| v == 0.0).count();
            let choice = (rng.symmetric().abs() * 4.0) as usize;
            let ok = match choice {
                // A row joins (while the rows stay well inside the free coordinates' room).
                0 if f.len() + fixed_count + 4 < n => {
                    let Some(i) = (0..m).find(|i| !f.rows.contains(i) && rng.symmetric() > 0.0) else {
                        continue;
                    };
                    let v: Vec<f64> = normals.column(i).iter().zip(&free).map(|(a, b)| a * b).collect();
                    f.fit(&normals, &v, &mut outside, &mut coefficients, &mut beta, &mut fitted);
                    let norm = outside.iter().map(|v| v * v).sum::<f64>().sqrt();
                    let unit: Vec<f64> = outside.iter().map(|v| v / norm).collect();
                    let q = f.len();
                    f.append(&normals, &free, i, &unit, &coefficients[..q], norm)
                }
                1 if f.len() > 0 => {
                    let i = f.rows[(rng.symmetric().abs() * f.len() as f64) as usize % f.len()];
                    f.remove(&normals, &free, i)
                }
                2 if f.len() + fixed_count + 4 < n => {
                    let Some(k) = (0..n).find(|&k| free[k] == 1.0 && rng.symmetric() > 0.3) else {
                        continue;
                    };
                    free[k] = 0.0;
                    f.fix(&normals, &free, k)
                }
                3 if fixed_count > 0 => {
                    let Some(k) = (0..n).find(|&k| free[k] == 0.0 && rng.symmetric() > 0.0) else {
                        continue;
                    };
                    free[k] = 1.0;
                    f.release(&normals, &free, k)
                }
                _ => continue,
            };
            assert!(ok, "step {step}: change {choice} failed");
            kinds[choice] += 1;
            let (orth, fit, fixed) = errors(&f, &normals, &free);
            assert!(
                orth < 1e-12 && fit < 1e-11 && fixed < 1e-14,
                "step {step} ({choice}): {orth:e} {fit:e} {fixed:e}"
            );
        }
        assert!(kinds.iter().all(|&k| k > 20), "every kind of change ran: {kinds:?}");
    }

    #[test]
    fn the_fit_splits_a_vector_into_the_rows_span_and_its_orthogonal_part() {
        let mut rng = Rng(0x2f69_3c4d_1b8a_7e55);
        let n = 10;
        let normals = DMatrix::from_fn(n, 3, |_, _| rng.symmetric());
        let mut free = vec![1.0; n];
        free[2] = 0.0;
        let mut f = ActiveRows::new(n);
        f.rows = vec![0, 2];
        assert!(f.refactor(&normals, &free));
        let v: Vec<f64> = (0..n).map(|k| rng.symmetric() * free[k]).collect();
        let (mut outside, mut coefficients, mut beta, mut fitted) =
            (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        f.fit(&normals, &v, &mut outside, &mut coefficients, &mut beta, &mut fitted);
        for k in 0..n {
            // v = N_{F,A}β + outside on the free coordinates, and outside ⟂ the rows there.
            assert!(
                (v[k] - (fitted[k] * free[k] + outside[k])).abs() < 1e-14,
                "coordinate {k}"
            );
        }
        for &i in &[0, 2] {
            let d: f64 = (0..n).map(|k| normals[(k, i)] * free[k] * outside[k]).sum();
            assert!(d.abs() < 1e-14, "row {i}: {d:e}");
        }
        // fitted is N_Aβ on every coordinate, the fixed one included.
        let want = normals[(2, 0)] * beta[0] + normals[(2, 2)] * beta[1];
        assert!((fitted[2] - want).abs() < 1e-15);
    }
}
