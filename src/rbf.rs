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
        if self.nodes_per_axis == 1 {
            0.0
        } else {
            -span + 2.0 * span * index as f64 / (self.nodes_per_axis - 1) as f64
        }
    }

    /// Centre `μ_i = (x, ẋ)` of node `i` (row-major: `i = ix·n + iv`).
    pub fn centre_of(&self, node: usize) -> (f64, f64) {
        let n = self.nodes_per_axis;
        (
            self.centre(node / n, self.x_span),
            self.centre(node % n, self.v_span),
        )
    }

    /// Basis vector `S(x, ẋ)` of eq. (6); entries past `node_count()` are zero.
    pub fn basis(&self, position: f64, velocity: f64) -> NodeVector {
        // The Gaussian of a squared distance factorises over the two inputs, so 2n
        // exponentials give all n² node values.
        let n = self.nodes_per_axis;
        let inv_width2 = 1.0 / (self.width * self.width);
        let mut along_x = [0.0; MAX_NODES_PER_AXIS];
        let mut along_v = [0.0; MAX_NODES_PER_AXIS];
        for i in 0..n {
            let dx = position - self.centre(i, self.x_span);
            let dv = velocity - self.centre(i, self.v_span);
            along_x[i] = (-dx * dx * inv_width2).exp();
            along_v[i] = (-dv * dv * inv_width2).exp();
        }
        let mut s = NodeVector::zeros();
        for ix in 0..n {
            for iv in 0..n {
                s[ix * n + iv] = along_x[ix] * along_v[iv];
            }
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
        let s = lattice.basis(x, v);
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

    #[test]
    fn lattice_corners_and_centre_are_where_spec_puts_them() {
        let lattice = RbfLattice::default();
        assert_eq!(lattice.centre_of(0), (-1.5, -7.5));
        assert_eq!(lattice.centre_of(12), (0.0, 0.0));
        assert_eq!(lattice.centre_of(24), (1.5, 7.5));
        // At a centre the node's own basis function is exactly one.
        assert_eq!(lattice.basis(1.5, 7.5)[24], 1.0);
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
