//! Anderson acceleration of the tension iterate (the implicit constraint force).
//!
//! Every pass of a substep maps the tension used for the wave speed, x, to the tension the
//! pass integrates, G(x). The map has one dominant negative eigenvalue (about −5 for the
//! default 4082-kg body: the body's inertia reacting to the normal accelerations that T·∂φ/∂s
//! drives along the whole line), so plain repetition diverges. Anderson mixing (type II) with
//! a short memory removes that mode: x⁺ = G(x) − ΔG·γ, γ = argmin ‖f − ΔF·γ‖, f = G(x) − x.
//!
//! The stored differences are a model of the map's Jacobian, which changes little from one
//! substep to the next, so they are kept: [`AndersonMemory`] is part of the dynamic state
//! (and of its snapshots), which makes a step's result a function of the state alone and
//! saves the passes that rebuilding the model at every communication step would cost.

/// Differences remembered.
pub const DEPTH: usize = 3;

/// The remembered differences ΔF, ΔG and their Gram matrix ΔFᵀΔF.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct AndersonMemory {
    /// ΔF, `DEPTH` slots of one value per node, slot-major.
    pub df: Vec<f64>,
    /// ΔG, same layout.
    pub dg: Vec<f64>,
    /// ΔFᵀΔF of the stored slots.
    pub gram: [[f64; DEPTH]; DEPTH],
    /// Slots in use (≤ `DEPTH`).
    pub len: usize,
    /// The slot written next (< `DEPTH`).
    pub head: usize,
}

impl AndersonMemory {
    /// No differences yet, for `n` nodes.
    pub fn new(n: usize) -> AndersonMemory {
        AndersonMemory {
            df: vec![0.0; DEPTH * n],
            dg: vec![0.0; DEPTH * n],
            gram: [[0.0; DEPTH]; DEPTH],
            len: 0,
            head: 0,
        }
    }

    /// Nodes the memory is sized for.
    pub fn nodes(&self) -> usize {
        self.df.len() / DEPTH
    }

    /// Makes `self` equal to `o` without allocating when the sizes match.
    pub fn copy_from(&mut self, o: &AndersonMemory) {
        self.df.clone_from(&o.df);
        self.dg.clone_from(&o.dg);
        self.gram = o.gram;
        self.len = o.len;
        self.head = o.head;
    }

    /// Heap bytes of the two arrays.
    pub fn heap_bytes(&self) -> usize {
        (self.df.capacity() + self.dg.capacity()) * std::mem::size_of::<f64>()
    }
}

/// The part of the iteration that lives only within one substep: the last residual and map
/// value, from which the next difference is formed.
#[derive(Clone, Debug, Default)]
pub struct Anderson {
    f_prev: Vec<f64>,
    g_prev: Vec<f64>,
    started: bool,
}

impl Anderson {
    /// Scratch for `n` nodes.
    pub fn new(n: usize) -> Anderson {
        Anderson {
            f_prev: vec![0.0; n],
            g_prev: vec![0.0; n],
            started: false,
        }
    }

    /// Heap bytes of the scratch.
    pub fn heap_bytes(&self) -> usize {
        (self.f_prev.capacity() + self.g_prev.capacity()) * std::mem::size_of::<f64>()
    }

    /// Starts a new fixed-point problem (the next substep): the memory's differences are kept
    /// as a first model of its Jacobian, no difference is formed across the two problems.
    pub fn restart(&mut self) {
        self.started = false;
    }

    /// Given the input `x` of the last pass and its output `g`, overwrites `x` with the next
    /// input and records the new difference in `mem`.
    pub fn next(&mut self, mem: &mut AndersonMemory, x: &mut [f64], g: &[f64]) {
        let n = x.len();
        debug_assert!(mem.nodes() == n && self.f_prev.len() == n);
        if self.started {
            let h = mem.head;
            let (df, dg) = (
                &mut mem.df[h * n..(h + 1) * n],
                &mut mem.dg[h * n..(h + 1) * n],
            );
            for i in 0..n {
                let f = g[i] - x[i];
                df[i] = f - self.f_prev[i];
                dg[i] = g[i] - self.g_prev[i];
            }
            mem.head = (h + 1) % DEPTH;
            mem.len = (mem.len + 1).min(DEPTH);
            for q in 0..mem.len {
                let v = dot(&mem.df[h * n..(h + 1) * n], &mem.df[q * n..(q + 1) * n]);
                mem.gram[h][q] = v;
                mem.gram[q][h] = v;
            }
        }
        for i in 0..n {
            self.f_prev[i] = g[i] - x[i];
            self.g_prev[i] = g[i];
        }
        let f_prev = &self.f_prev[..n];
        self.started = true;
        let m = mem.len;
        // Normal equations (ΔFᵀΔF) γ = ΔFᵀ f, with a little Tikhonov regularisation.
        let mut a = nalgebra::SMatrix::<f64, DEPTH, DEPTH>::zeros();
        let mut r = nalgebra::SVector::<f64, DEPTH>::zeros();
        for p in 0..m {
            for q in 0..m {
                a[(p, q)] = mem.gram[p][q];
            }
            r[p] = dot(&mem.df[p * n..(p + 1) * n], f_prev);
        }
        let scale = (0..m).fold(0.0f64, |s, p| s.max(a[(p, p)]));
        for p in 0..DEPTH {
            a[(p, p)] += if p < m { 1e-12 * scale } else { 1.0 };
        }
        let gamma = if m > 0 && scale > 0.0 {
            a.lu().solve(&r).unwrap_or_else(nalgebra::SVector::zeros)
        } else {
            nalgebra::SVector::zeros()
        };
        x.copy_from_slice(g);
        for p in 0..m {
            let gp = gamma[p];
            for (xi, d) in x.iter_mut().zip(&mem.dg[p * n..(p + 1) * n]) {
                *xi -= gp * d;
            }
        }
    }
}

#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A linear map with one strongly negative eigenvalue and the rest small, like the
    /// tension iteration: plain repetition diverges, Anderson mixing converges, and a second
    /// problem with the same Jacobian converges in fewer passes from the remembered
    /// differences than from none.
    #[test]
    fn converges_where_repetition_diverges_and_memory_helps_the_next_problem() {
        let n = 12;
        let v: Vec<f64> = (0..n).map(|i| 1.0 + 0.1 * i as f64).collect();
        let vv: f64 = v.iter().map(|x| x * x).sum();
        let map = |x: &[f64], b: f64| -> Vec<f64> {
            let p: f64 = x.iter().zip(&v).map(|(a, c)| a * c).sum::<f64>() / vv;
            (0..n)
                .map(|i| -5.0 * p * v[i] + 0.005 * x[(i + 1) % n] + b * (1.0 + i as f64))
                .collect()
        };
        let solve = |mem: &mut AndersonMemory, b: f64| -> usize {
            let mut acc = Anderson::new(n);
            let mut x = vec![0.0; n];
            for k in 0..60 {
                let g = map(&x, b);
                let res = g
                    .iter()
                    .zip(&x)
                    .fold(0.0f64, |m, (a, c)| m.max((a - c).abs()));
                if res < 1e-12 {
                    return k;
                }
                acc.next(mem, &mut x, &g);
            }
            panic!("no convergence");
        };
        // Repetition diverges.
        let mut x = vec![0.0; n];
        for _ in 0..20 {
            x = map(&x, 1.0);
        }
        assert!(x.iter().any(|a| a.abs() > 1e6));
        let mut mem = AndersonMemory::new(n);
        solve(&mut mem, 1.0);
        let with_memory = solve(&mut mem, 1.1);
        let fresh = solve(&mut AndersonMemory::new(n), 1.1);
        println!("{with_memory} passes with the memory of a similar problem, {fresh} without");
        assert!(
            with_memory < fresh,
            "{with_memory} passes with the memory of a similar problem, {fresh} without"
        );
    }
}
