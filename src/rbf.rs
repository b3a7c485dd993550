//! The Gaussian RBF network `Ŵᵀ S(x, ẋ)` on a regular n×n lattice (paper eq. 5–6, SPEC §2).

use crate::params::{check, ParameterError, Rule};
use nalgebra::SVector;
use serde::{Deserialize, Serialize};

/// Largest lattice size per input dimension.
pub const MAX_NODES_PER_AXIS: usize = 10;
/// Capacity of the fixed-size basis and weight vectors.
pub const MAX_NODES: usize = MAX_NODES_PER_AXIS * MAX_NODES_PER_AXIS;

/// A vector over the network's nodes; only the first `node_count()` entries are used.
pub type NodeVector = SVector<f64, MAX_NODES>;

/// Lattice geometry: centres evenly spaced over `[−x_span, x_span] × [−v_span, v_span]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RbfLattice {
    /// Nodes per input dimension `n` (the network has n² nodes).
    pub nodes_per_axis: usize,
    /// Half-range of the centres along `x` (m).
    pub x_span: f64,
    /// Half-range of the centres along `ẋ` (m/s).
    pub v_span: f64,
    /// Gaussian width `η` of eq. (6).
    pub width: f64,
}

impl Default for RbfLattice {
    fn default() -> Self {
        Self {
            nodes_per_axis: 5,
            x_span: 1.5,
            v_span: 7.5,
            width: 3.75,
        }
    }
}

impl RbfLattice {
    pub fn validate(&self) -> Result<(), ParameterError> {
        check(
            "rbf_nodes",
            self.nodes_per_axis as f64,
            Rule::Within(1.0, MAX_NODES_PER_AXIS as f64),
        )?;
        check("rbf_x_span", self.x_span, Rule::NonNegative)?;
        check("rbf_v_span", self.v_span, Rule::NonNegative)?;
        check("rbf_width", self.width, Rule::Positive)?;
        Ok(())
    }

    /// Number of nodes `l = n²`.
    pub fn node_count(&self) -> usize {
        self.nodes_per_axis * self.nodes_per_axis
    }

    /// Centre coordinate `index` of `n` evenly spaced over `[−span, span]`.
    fn centre(&self, index: usize, span: f64) -> f64 {
        centre(self.nodes_per_axis, index, span)
    }

    /// Centre `μ_i = (x, ẋ)` of node `i` (row-major: `i = ix·n + iv`).
    pub fn centre_of(&self, node: usize) -> (f64, f64) {
        let n = self.nodes_per_axis;
        (
            self.centre(node / n, self.x_span),
            self.centre(node % n, self.v_span),
        )
    }

    /// The network on this lattice, with the constants its evaluation needs.
    pub fn network(&self) -> RbfNetwork {
        RbfNetwork::new(self)
    }

    /// `S(x, ẋ)` of eq. (6).
    pub fn basis(&self, position: f64, velocity: f64) -> Basis {
        self.network().basis(position, velocity)
    }
}

/// Coordinate of centre `index` of `n` evenly spaced over `[−span, span]`.
fn centre(n: usize, index: usize, span: f64) -> f64 {
    if n == 1 {
        0.0
    } else {
        -span + 2.0 * span * index as f64 / (n - 1) as f64
    }
}

/// One input axis of the lattice: its centres and the constant of the Gaussians' recurrence.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Axis {
    span: f64,
    /// Centre spacing `Δ` (0 with a single node).
    spacing: f64,
    /// `1/Δ`, 0 with a single node or all centres at 0.
    inv_spacing: f64,
    /// `exp(−2Δ²/η²)`: the factor by which the ratio of neighbouring Gaussians shrinks from
    /// one pair of nodes to the next.
    ratio_step: f64,
}

/// Below this `ratio_step`, the ratio on one side of the nearest node is computed directly
/// rather than as `ratio_step` over the other side's, which could underflow to 0.
const DIVIDED_RATIO_MIN: f64 = 1e-150;

impl Axis {
    fn new(n: usize, span: f64, inv_width2: f64) -> Self {
        let spacing = if n > 1 {
            2.0 * span / (n - 1) as f64
        } else {
            0.0
        };
        Self {
            span,
            spacing,
            inv_spacing: if spacing > 0.0 { 1.0 / spacing } else { 0.0 },
            ratio_step: (-2.0 * spacing * spacing * inv_width2).exp(),
        }
    }

    /// `exp(−(input − c_i)²/η²)` for the first `n` centres `c_i`, into `out`.
    ///
    /// The Gaussian of the nearest centre is computed directly, the others by the recurrence of
    /// a uniform lattice: with `d = input − c_i`, `g_{i+1}/g_i = exp((2dΔ − Δ²)/η²)`, and
    /// moving one node on multiplies that ratio by `exp(−2Δ²/η²)`. Going outwards from the
    /// nearest centre every ratio is at most 1, so nothing overflows, and two exponentials per
    /// axis (three when a tiny `ratio_step` could underflow) replace one per node.
    fn gaussians(
        &self,
        n: usize,
        input: f64,
        inv_width2: f64,
        out: &mut [f64; MAX_NODES_PER_AXIS],
    ) {
        let n = n.min(MAX_NODES_PER_AXIS);
        if n == 0 {
            return;
        }
        let last = n - 1;
        // NaN saturates to 0 in the cast: any node then, as every value is NaN anyway.
        // Rounded by truncating after the clamp to [0, last] (`round` is a libm call on
        // baseline x86-64); any node would do, the nearest keeps the recurrence short.
        let nearest =
            ((input + self.span) * self.inv_spacing + 0.5).clamp(0.0, last as f64) as usize;
        let d = input - centre(n, nearest, self.span);
        out[nearest] = (-d * d * inv_width2).exp();
        if n == 1 {
            return;
        }
        let (spacing, step) = (self.spacing, self.ratio_step);
        let exponent = |sign: f64| (sign * 2.0 * d - spacing) * spacing * inv_width2;
        let (up, down) = if nearest == 0 {
            (exponent(1.0).exp(), 0.0)
        } else if nearest == last {
            (0.0, exponent(-1.0).exp())
        } else if step < DIVIDED_RATIO_MIN {
            (exponent(1.0).exp(), exponent(-1.0).exp())
        } else if d >= 0.0 {
            // Both ratios lie in [step, 1] and multiply to `step`: divide into the larger.
            let up = exponent(1.0).exp();
            (up, step / up)
        } else {
            let down = exponent(-1.0).exp();
            (step / down, down)
        };
        let mut ratio = up;
        for i in nearest + 1..n {
            out[i] = out[i - 1] * ratio;
            ratio *= step;
        }
        let mut ratio = down;
        for i in (0..nearest).rev() {
            out[i] = out[i + 1] * ratio;
            ratio *= step;
        }
    }
}

/// The RBF network of a lattice: its geometry and the constants derived from it once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RbfNetwork {
    /// `n`, capped at [`MAX_NODES_PER_AXIS`] (validation rejects more).
    nodes_per_axis: usize,
    /// `1/η²`.
    inv_width2: f64,
    x: Axis,
    v: Axis,
}

impl RbfNetwork {
    pub fn new(lattice: &RbfLattice) -> Self {
        let n = lattice.nodes_per_axis.min(MAX_NODES_PER_AXIS);
        let inv_width2 = 1.0 / (lattice.width * lattice.width);
        Self {
            nodes_per_axis: n,
            inv_width2,
            x: Axis::new(n, lattice.x_span, inv_width2),
            v: Axis::new(n, lattice.v_span, inv_width2),
        }
    }

    /// `S(x, ẋ)` of eq. (6).
    pub fn basis(&self, position: f64, velocity: f64) -> Basis {
        // The Gaussian of a squared distance factorises over the two inputs, so 2n
        // one-dimensional Gaussians give all n² node values.
        let n = self.nodes_per_axis;
        let mut basis = Basis {
            nodes_per_axis: n,
            along_x: [0.0; MAX_NODES_PER_AXIS],
            along_v: [0.0; MAX_NODES_PER_AXIS],
        };
        self.x
            .gaussians(n, position, self.inv_width2, &mut basis.along_x);
        self.v
            .gaussians(n, velocity, self.inv_width2, &mut basis.along_v);
        basis
    }
}

/// `S(x, ẋ)` in factored form: node `i = ix·n + iv` is `s_i = along_x[ix]·along_v[iv]`.
///
/// Serialisable because a controller FMU's state holds the evaluation its `u` was held from.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Basis {
    nodes_per_axis: usize,
    along_x: [f64; MAX_NODES_PER_AXIS],
    along_v: [f64; MAX_NODES_PER_AXIS],
}

impl Basis {
    /// Nodes per input dimension `n`.
    pub fn nodes_per_axis(&self) -> usize {
        self.nodes_per_axis
    }

    /// Number of nodes `l = n²`.
    pub fn node_count(&self) -> usize {
        self.nodes_per_axis * self.nodes_per_axis
    }

    /// `s_i` for every node in order.
    pub fn nodes(&self) -> impl Iterator<Item = f64> + '_ {
        let n = self.nodes_per_axis;
        self.along_x[..n]
            .iter()
            .flat_map(move |&sx| self.along_v[..n].iter().map(move |&sv| sx * sv))
    }

    /// Calls `update(ŵ_i, s_i)` for every node `i` in order.
    pub fn update_weights(&self, weights: &mut NodeVector, mut update: impl FnMut(&mut f64, f64)) {
        let n = self.nodes_per_axis;
        if n == 0 {
            return;
        }
        let rows = weights.as_mut_slice()[..n * n].chunks_exact_mut(n);
        for (row, &sx) in rows.zip(&self.along_x[..n]) {
            for (w, &sv) in row.iter_mut().zip(&self.along_v[..n]) {
                update(w, sx * sv);
            }
        }
    }

    /// `Ŵᵀ·S` over the used nodes, one partial sum per row of the lattice.
    pub fn dot(&self, weights: &NodeVector) -> f64 {
        let n = self.nodes_per_axis;
        let mut total = 0.0;
        for (ix, &sx) in self.along_x[..n].iter().enumerate() {
            let row = &weights.as_slice()[ix * n..(ix + 1) * n];
            let mut partial = 0.0;
            for (w, &sv) in row.iter().zip(&self.along_v[..n]) {
                partial += w * (sx * sv);
            }
            total += partial;
        }
        total
    }

    /// The whole vector `S`; entries past `node_count()` are zero.
    pub fn to_vector(&self) -> NodeVector {
        let mut s = NodeVector::zeros();
        for (entry, value) in s.iter_mut().zip(self.nodes()) {
            *entry = value;
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn basis_matches_eq6_node_by_node() {
        let lattice = RbfLattice::default();
        let (x, v) = (0.37, -2.9);
        let s = lattice.basis(x, v).to_vector();
        for i in 0..lattice.node_count() {
            let (cx, cv) = lattice.centre_of(i);
            let d2 = (x - cx).powi(2) + (v - cv).powi(2);
            let direct = (-d2 / lattice.width.powi(2)).exp();
            assert!((s[i] - direct).abs() < 1e-15, "node {i}");
        }
        assert!(s
            .rows(lattice.node_count(), MAX_NODES - lattice.node_count())
            .iter()
            .all(|&e| e == 0.0));
    }

    /// The largest deviation of the recurrence from `exp` node by node, relative to the value
    /// and to `exp`'s own condition `max(1, |ln g|)` (an argument rounded by one ulp moves
    /// `g = exp(−a)` by `a` ulps), over inputs inside and far outside `lattice` where the direct
    /// value is a normal number; and the plain relative deviation of the values above 10⁻⁶.
    fn recurrence_deviation(lattice: &RbfLattice) -> (f64, f64) {
        let network = lattice.network();
        let n = lattice.nodes_per_axis;
        let inv_width2 = 1.0 / (lattice.width * lattice.width);
        let (mut conditioned, mut significant): (f64, f64) = (0.0, 0.0);
        for (axis, span) in [(network.x, lattice.x_span), (network.v, lattice.v_span)] {
            let reach = 3.0 * span + 5.0 * lattice.width;
            for k in 0..=4000 {
                let input = -reach + 2.0 * reach * k as f64 / 4000.0;
                let mut out = [f64::NAN; MAX_NODES_PER_AXIS];
                axis.gaussians(n, input, inv_width2, &mut out);
                for (i, &value) in out.iter().enumerate().take(n) {
                    let d = input - centre(n, i, span);
                    let direct = (-d * d * inv_width2).exp();
                    if direct > 1e-290 {
                        let relative = (value - direct).abs() / direct;
                        conditioned = conditioned.max(relative / direct.ln().abs().max(1.0));
                        if direct >= 1e-6 {
                            significant = significant.max(relative);
                        }
                    } else {
                        assert!(value.abs() <= 1e-280, "{value:e} vs {direct:e}");
                    }
                }
            }
        }
        (significant, conditioned)
    }

    #[test]
    fn gaussian_recurrence_agrees_with_direct_exponentials() {
        let default = RbfLattice::default();
        for lattice in [
            default,
            RbfLattice {
                nodes_per_axis: 10,
                ..default
            },
            RbfLattice {
                nodes_per_axis: 2,
                ..default
            },
            RbfLattice {
                nodes_per_axis: 1,
                ..default
            },
            // Narrow Gaussians: the ratio step is ~1e-100 (divided) and ~1e-196 (direct).
            RbfLattice {
                nodes_per_axis: 7,
                width: 0.1,
                ..default
            },
            RbfLattice {
                nodes_per_axis: 10,
                width: 0.035,
                ..default
            },
            // Wide Gaussians, and all centres at the origin.
            RbfLattice {
                nodes_per_axis: 10,
                width: 50.0,
                ..default
            },
            RbfLattice {
                nodes_per_axis: 4,
                x_span: 0.0,
                v_span: 0.0,
                ..default
            },
        ] {
            let (significant, conditioned) = recurrence_deviation(&lattice);
            println!(
                "{lattice:?}: max relative deviation {significant:e} for values >= 1e-6, \
                 {conditioned:e} per unit of exp's condition overall"
            );
            assert!(significant < 1e-14, "{lattice:?}: {significant:e}");
            assert!(conditioned < 1e-14, "{lattice:?}: {conditioned:e}");
        }
    }

    #[test]
    fn dot_and_nodes_agree_with_the_whole_vector() {
        let lattice = RbfLattice {
            nodes_per_axis: 7,
            ..RbfLattice::default()
        };
        let basis = lattice.basis(-0.4, 3.3);
        let weights = NodeVector::from_fn(|i, _| (i as f64 * 0.37).sin());
        let s = basis.to_vector();
        let expected: f64 = (0..49).map(|i| weights[i] * s[i]).sum();
        assert!((basis.dot(&weights) - expected).abs() < 1e-14);
        assert_eq!(basis.nodes().count(), 49);
    }

    #[test]
    fn lattice_corners_and_centre_are_where_spec_puts_them() {
        let lattice = RbfLattice::default();
        assert_eq!(lattice.centre_of(0), (-1.5, -7.5));
        assert_eq!(lattice.centre_of(12), (0.0, 0.0));
        assert_eq!(lattice.centre_of(24), (1.5, 7.5));
        // At a centre the node's own basis function is exactly one.
        assert_eq!(lattice.basis(1.5, 7.5).to_vector()[24], 1.0);
    }

    #[test]
    fn invalid_geometry_is_rejected() {
        for (lattice, name) in [
            (
                RbfLattice {
                    nodes_per_axis: 0,
                    ..Default::default()
                },
                "rbf_nodes",
            ),
            (
                RbfLattice {
                    nodes_per_axis: 11,
                    ..Default::default()
                },
                "rbf_nodes",
            ),
            (
                RbfLattice {
                    width: 0.0,
                    ..Default::default()
                },
                "rbf_width",
            ),
            (
                RbfLattice {
                    x_span: -1.0,
                    ..Default::default()
                },
                "rbf_x_span",
            ),
        ] {
            assert_eq!(lattice.validate().unwrap_err().name, name);
        }
    }
}
