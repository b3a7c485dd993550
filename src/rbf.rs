//! The Gaussian RBF network `Ŵᵀ S(x, ẋ)` on a regular n×n lattice (paper eq. 5–6, SPEC §2).

use crate::exponential::{exp, exp_pair};
use crate::params::{check, ParameterError, Rule};
use crate::trig::ROUNDING_SHIFT;
use nalgebra::SVector;
use serde::{Deserialize, Serialize};

/// Largest lattice size per input dimension: the 21×21 lattice is the largest the issue
/// benchmarks. A step touches only the n² nodes in use, so the capacity costs no time, only
/// the weights' memory (3.5 KB per controller).
pub const MAX_NODES_PER_AXIS: usize = 21;
/// Capacity of the fixed-size weight vector.
pub const MAX_NODES: usize = MAX_NODES_PER_AXIS * MAX_NODES_PER_AXIS;

/// A vector over the network's nodes; only the first `node_count()` entries are used.
pub type NodeVector = SVector<f64, MAX_NODES>;

/// Evaluates `$body` with the const `$N` equal to the lattice width `$n` (1 ..= the
/// capacity), or gives `$empty` for no nodes: a row's loop over a width known at compile time
/// unrolls, where one over a width known only at run time spent more on its own bookkeeping
/// than on the 5 nodes of the paper's rows.
macro_rules! with_width {
    ($n:expr, $empty:expr, |$N:ident| $body:expr) => {
        with_width!(@arms $n, $empty, $N, $body;
            1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16 17 18 19 20 21)
    };
    (@arms $n:expr, $empty:expr, $N:ident, $body:expr; $($width:literal)*) => {
        match $n {
            $($width => {
                const $N: usize = $width;
                $body
            })*
            _ => $empty,
        }
    };
}
// `with_width!` lists every width up to the capacity.
const _: () = assert!(MAX_NODES_PER_AXIS == 21);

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
    /// `ratio_step^(k·RESTART_EVERY)` for k = 0, 1, …, each from its own exponential.
    jumps: [f64; SEGMENTS],
    /// The centres `c_i`, as [`centre`] gives them: a lookup rather than a division per
    /// evaluation.
    centres: [f64; MAX_NODES_PER_AXIS],
}

/// Nodes a walk's ratio recurrence runs before its ratio is taken afresh from the first one.
const RESTART_EVERY: usize = 8;
/// Segments of a walk over up to [`MAX_NODES_PER_AXIS`] − 1 nodes on one side.
const SEGMENTS: usize = (MAX_NODES_PER_AXIS - 2) / RESTART_EVERY + 1;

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
        let exponent = -2.0 * spacing * spacing * inv_width2;
        Self {
            span,
            spacing,
            inv_spacing: if spacing > 0.0 { 1.0 / spacing } else { 0.0 },
            ratio_step: exponent.exp(),
            jumps: std::array::from_fn(|k| match k {
                0 => 1.0,
                _ => ((k * RESTART_EVERY) as f64 * exponent).exp(),
            }),
            centres: std::array::from_fn(|i| centre(n, i, span)),
        }
    }

    /// The walk over this axis's `n ≥ 1` Gaussians `exp(−(input − c_i)²/η²)` outwards from
    /// the centre nearest `input`, begun: the nearest node, `input`'s distance `d` to its
    /// centre, and the argument of the walk's one exponential, which [`Start::walk`] takes.
    ///
    /// With `d = input − c_i`, `g_{i+1}/g_i = exp((2dΔ − Δ²)/η²)`, and moving one node on
    /// multiplies that ratio by `exp(−2Δ²/η²)`. Going outwards from the nearest centre every
    /// ratio is at most 1, so nothing overflows, and one exponential (two when a tiny
    /// `ratio_step` could underflow) replaces one per node.
    #[inline(always)]
    fn start(&self, n: usize, input: f64, inv_width2: f64) -> Start {
        let last = n.max(1) - 1;
        // Rounded by the shift's addition after the clamp to [0, last] (`round` is a libm call
        // on baseline x86-64, a saturating cast a dozen instructions); any node would do, the
        // nearest keeps the recurrence short. A NaN stays NaN through the clamp and ends at the
        // integer `min`: any node then, as every value is NaN anyway.
        let position = ((input + self.span) * self.inv_spacing).clamp(0.0, last as f64);
        let rounded = (position + ROUNDING_SHIFT).to_bits();
        let nearest = (rounded.wrapping_sub(ROUNDING_SHIFT.to_bits()) as usize).min(last);
        let d = input - self.centres[nearest];
        // The ratio upwards unless there is none, or the one downwards is the larger (the
        // other is then `ratio_step` divided by it).
        let upwards = nearest != last && (nearest == 0 || d >= 0.0);
        let sign = if upwards { 1.0 } else { -1.0 };
        Start {
            last,
            nearest,
            d,
            upwards,
            argument: self.ratio_exponent(sign, d, inv_width2),
        }
    }

    /// `ln(g_{i±1}/g_i) = (±2dΔ − Δ²)/η²`.
    #[inline(always)]
    fn ratio_exponent(&self, sign: f64, d: f64, inv_width2: f64) -> f64 {
        (sign * 2.0 * d - self.spacing) * self.spacing * inv_width2
    }
}

/// A walk begun by [`Axis::start`], waiting for its exponential.
#[derive(Debug, Clone, Copy)]
struct Start {
    last: usize,
    nearest: usize,
    /// `input − c_nearest`.
    d: f64,
    /// Whether `argument` is that of the ratio upwards (else downwards).
    upwards: bool,
    argument: f64,
}

impl Start {
    /// The walk over `axis`, given `ratio = exp(argument)`.
    #[inline(always)]
    fn walk<'a>(&self, axis: &'a Axis, ratio: f64, inv_width2: f64) -> Walk<'a> {
        let (nearest, step) = (self.nearest, axis.ratio_step);
        let (up, down) = if self.last == 0 {
            (0.0, 0.0)
        } else if nearest == 0 {
            (ratio, 0.0)
        } else if nearest == self.last {
            (0.0, ratio)
        } else if step < DIVIDED_RATIO_MIN {
            let other = |sign| exp(axis.ratio_exponent(sign, self.d, inv_width2));
            if self.upwards {
                (ratio, other(-1.0))
            } else {
                (other(1.0), ratio)
            }
        } else if self.upwards {
            // Both ratios lie in [step, 1] and multiply to `step`: divide into the larger.
            (ratio, step / ratio)
        } else {
            (step / ratio, ratio)
        };
        Walk {
            nearest,
            up,
            down,
            step,
            jumps: &axis.jumps,
        }
    }
}

/// One axis of `S` in the recurrence's form: from the node `nearest`, each neighbour's
/// Gaussian is the previous one times a ratio that shrinks by `step` per node.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Walk<'a> {
    nearest: usize,
    /// `g_{nearest+1}/g_nearest`.
    up: f64,
    /// `g_{nearest−1}/g_nearest`.
    down: f64,
    /// `exp(−2Δ²/η²)`.
    step: f64,
    /// `step^(k·RESTART_EVERY)`, k = 0, 1, …: every product of the ratio's recurrence adds a
    /// rounding that all later nodes inherit, so its error grows with the square of the
    /// walk's length; a long walk takes its ratio afresh as the first ratio times these.
    /// The axis's own, not a copy.
    jumps: &'a [f64; SEGMENTS],
}

impl Walk<'_> {
    /// `start·g_i/g_nearest` for the `N` nodes of the lattice's width into `axis`.
    ///
    /// The walk runs `N − 1` nodes both ways from [`WALK_CENTRE`], whichever node is the
    /// nearest, so its loops have a fixed length (and unroll); the axis's nodes are then the
    /// window `nearest` below the centre. Nodes past the lattice's ends only underflow, as
    /// every ratio outwards is at most 1 (and 0 past an end node).
    #[inline(always)]
    fn fill<const N: usize>(&self, axis: &mut AxisValues, start: f64) {
        let values = &mut axis.values;
        values[WALK_CENTRE] = start;
        let (mut up, mut down) = (start, start);
        // Outwards in segments of `RESTART_EVERY` nodes, each segment's first ratio fresh.
        for (k, segment) in (1..N).step_by(RESTART_EVERY).enumerate() {
            // The first segment's jump is 1 (and known so only here): no product.
            let (mut ratio_up, mut ratio_down) = match k {
                0 => (self.up, self.down),
                _ => (self.up * self.jump(k), self.down * self.jump(k)),
            };
            for i in segment..(segment + RESTART_EVERY).min(N) {
                up *= ratio_up;
                ratio_up *= self.step;
                down *= ratio_down;
                ratio_down *= self.step;
                values[WALK_CENTRE + i] = up;
                values[WALK_CENTRE - i] = down;
            }
        }
        axis.first = WALK_CENTRE - self.nearest.min(N - 1);
    }

    /// `step^(k·RESTART_EVERY)`.
    #[inline(always)]
    fn jump(&self, k: usize) -> f64 {
        // k < SEGMENTS for any walk within the capacity (the network caps n); the `min` only
        // keeps the index in bounds without a panic path.
        self.jumps[k.min(SEGMENTS - 1)]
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
        let mut basis = Basis::EMPTY;
        self.basis_into(&mut basis, position, velocity);
        basis
    }

    /// [`RbfNetwork::basis`] written into `basis` in place: an evaluation holds its basis,
    /// and building it there saves copying a few hundred bytes per evaluation.
    pub fn basis_into(&self, basis: &mut Basis, position: f64, velocity: f64) {
        // The Gaussian of a squared distance factorises over the two inputs: every node is
        // the nearest node's value, one exponential of both distances, times one ratio of
        // each axis's walk.
        let n = self.claim(basis);
        let walks = self.walks(position, velocity);
        with_width!(n, (), |N| Self::fill_basis::<N>(basis, walks))
    }

    /// [`RbfNetwork::basis_into`] and the network's output `Ŵᵀ·S` on that basis
    /// ([`Basis::dot`]), in one pass at the lattice's width.
    pub fn output_into(
        &self,
        basis: &mut Basis,
        weights: &NodeVector,
        position: f64,
        velocity: f64,
    ) -> f64 {
        let n = self.claim(basis);
        let walks = self.walks(position, velocity);
        with_width!(n, 0.0, |N| {
            Self::fill_basis::<N>(basis, walks);
            basis.dot_fixed::<N>(weights)
        })
    }

    /// Makes `basis` one of this lattice's, and returns its width `n`.
    #[inline(always)]
    fn claim(&self, basis: &mut Basis) -> usize {
        // `nodes_per_axis` is capped at the capacity already. Another lattice's values may
        // be left outside the windows the walks write; nothing reads them.
        basis.nodes_per_axis = self.nodes_per_axis;
        self.nodes_per_axis
    }

    /// Both axes' walks for `position`, `velocity`, and the nearest node's value.
    #[inline(always)]
    fn walks(&self, position: f64, velocity: f64) -> (Walk<'_>, Walk<'_>, f64) {
        let (n, inv_width2) = (self.nodes_per_axis, self.inv_width2);
        let (start_x, start_v) = (
            self.x.start(n, position, inv_width2),
            self.v.start(n, velocity, inv_width2),
        );
        // Both walks' exponentials side by side: about 25 instructions fewer than one by one.
        let [ratio_x, ratio_v] = exp_pair([start_x.argument, start_v.argument]);
        let (dx, dv) = (start_x.d, start_v.d);
        (
            start_x.walk(&self.x, ratio_x, inv_width2),
            start_v.walk(&self.v, ratio_v, inv_width2),
            exp(-(dx * dx + dv * dv) * inv_width2),
        )
    }

    /// The first `N` factors of each axis, `N` the lattice's width, from the walks.
    // Only this part is compiled once per width: the walks with their exponentials once per
    // width made the code 110 KB larger for 17 instructions per evaluation at 5×5.
    #[inline(always)]
    fn fill_basis<const N: usize>(
        basis: &mut Basis,
        (walk_x, walk_v, peak): (Walk<'_>, Walk<'_>, f64),
    ) {
        walk_x.fill::<N>(&mut basis.along_x, peak);
        walk_v.fill::<N>(&mut basis.along_v, 1.0);
    }
}

/// `S(x, ẋ)` in factored form: node `i = ix·n + iv` is `s_i = s_x[ix]·s_v[iv]`, where the
/// factors along `x` start from the nearest node's value and those along `ẋ` from 1. Each
/// axis is expanded once, when the basis is computed: the law's dot product and the weights'
/// update then read the `2n` factors, never the walks.
#[derive(Debug, Clone, Copy)]
pub struct Basis {
    nodes_per_axis: usize,
    /// `s_x`.
    along_x: AxisValues,
    /// `s_v`.
    along_v: AxisValues,
}

/// One axis's factors as a walk writes them: the nearest node's at [`WALK_CENTRE`], the
/// others outwards from it; the axis's `n` nodes are `values[first..first + n]`.
#[derive(Debug, Clone, Copy)]
struct AxisValues {
    values: [f64; WALK_SPAN],
    first: usize,
}

/// Where a walk puts the nearest node's value: `MAX_NODES_PER_AXIS − 1` nodes fit either side.
const WALK_CENTRE: usize = MAX_NODES_PER_AXIS - 1;
const WALK_SPAN: usize = 2 * MAX_NODES_PER_AXIS - 1;

impl AxisValues {
    const EMPTY: Self = Self {
        values: [0.0; WALK_SPAN],
        first: WALK_CENTRE,
    };

    /// The `n ≤ MAX_NODES_PER_AXIS` nodes of the axis.
    #[inline(always)]
    fn nodes(&self, n: usize) -> &[f64] {
        // `first ≤ WALK_CENTRE`, so the window fits; the `min` only spares a panic path.
        &self.values[self.first.min(WALK_CENTRE)..][..n]
    }

    /// [`AxisValues::nodes`] for the width `N`.
    #[inline(always)]
    fn fixed<const N: usize>(&self) -> &[f64; N] {
        self.values[self.first.min(WALK_CENTRE)..]
            .first_chunk::<N>()
            .expect("kernel widths are at most the capacity")
    }
}

/// Bases are equal when their lattices' nodes are: the values outside the windows are
/// scratch.
impl PartialEq for Basis {
    fn eq(&self, other: &Self) -> bool {
        self.nodes_per_axis == other.nodes_per_axis && self.axes() == other.axes()
    }
}

impl Default for Basis {
    fn default() -> Self {
        Self::EMPTY
    }
}

impl Basis {
    /// No nodes: what [`RbfNetwork::basis_into`] writes over.
    pub const EMPTY: Self = Self {
        nodes_per_axis: 0,
        along_x: AxisValues::EMPTY,
        along_v: AxisValues::EMPTY,
    };

    /// Nodes per input dimension `n`.
    pub fn nodes_per_axis(&self) -> usize {
        self.nodes_per_axis
    }

    /// Number of nodes `l = n²`.
    pub fn node_count(&self) -> usize {
        self.nodes_per_axis * self.nodes_per_axis
    }

    /// The two axes' factors over the `n` nodes the capacity holds (a decoded basis may
    /// claim more).
    #[inline(always)]
    fn axes(&self) -> (&[f64], &[f64]) {
        let n = self.nodes_per_axis.min(MAX_NODES_PER_AXIS);
        (self.along_x.nodes(n), self.along_v.nodes(n))
    }

    /// `s_i` for every node in order.
    pub fn nodes(&self) -> impl Iterator<Item = f64> + '_ {
        let (along_x, along_v) = self.axes();
        along_x
            .iter()
            .flat_map(move |&sx| along_v.iter().map(move |&sv| sx * sv))
    }

    /// Calls `update(ŵ_i, s_i)` for every node `i`.
    pub fn update_weights(&self, weights: &mut NodeVector, update: impl FnMut(&mut f64, f64)) {
        self.update_weights_scaled(weights, 1.0, update);
    }

    /// Calls `update(ŵ_i, (scale·s_x)·s_v)` for every node `i` in order (`scale·s_i` up to
    /// rounding), with the scale applied once per row of the lattice rather than per node.
    #[inline]
    pub fn update_weights_scaled(
        &self,
        weights: &mut NodeVector,
        scale: f64,
        mut update: impl FnMut(&mut f64, f64),
    ) {
        let n = self.nodes_per_axis.min(MAX_NODES_PER_AXIS);
        with_width!(n, (), |N| {
            let (along_x, along_v) = self.fixed_axes::<N>();
            let (rows, _) = weights.as_mut_slice()[..N * N].as_chunks_mut::<N>();
            for (row, &sx) in rows.iter_mut().zip(along_x) {
                let c = sx * scale;
                for (w, &sv) in row.iter_mut().zip(along_v) {
                    update(w, c * sv);
                }
            }
        })
    }

    /// `Ŵᵀ·S` over the used nodes: the weights of each lattice row times that row's factor
    /// along `x`, summed column by column, then the columns against the factors along `ẋ`.
    #[inline]
    pub fn dot(&self, weights: &NodeVector) -> f64 {
        let n = self.nodes_per_axis.min(MAX_NODES_PER_AXIS);
        with_width!(n, 0.0, |N| self.dot_fixed::<N>(weights))
    }

    /// [`Basis::dot`] at the width `N`.
    #[inline(always)]
    fn dot_fixed<const N: usize>(&self, weights: &NodeVector) -> f64 {
        let (along_x, along_v) = self.fixed_axes::<N>();
        let (rows, _) = weights.as_slice()[..N * N].as_chunks::<N>();
        // Column sums are independent of each other, so a row's nodes are added side by side
        // rather than one after the other.
        let mut columns = [0.0; N];
        for (row, &sx) in rows.iter().zip(along_x) {
            for (column, &w) in columns.iter_mut().zip(row) {
                *column += sx * w;
            }
        }
        let mut total = 0.0;
        for (column, &sv) in columns.iter().zip(along_v) {
            total += column * sv;
        }
        total
    }

    /// The two axes' first `N` factors, for a kernel of fixed width `N ≤ MAX_NODES_PER_AXIS`.
    #[inline(always)]
    fn fixed_axes<const N: usize>(&self) -> (&[f64; N], &[f64; N]) {
        (self.along_x.fixed::<N>(), self.along_v.fixed::<N>())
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

    /// `exp(−‖(x, ẋ) − μ_i‖²/η²)` of eq. (6) for node `i`, straight from the formula.
    fn direct(lattice: &RbfLattice, node: usize, x: f64, v: f64) -> f64 {
        let (cx, cv) = lattice.centre_of(node);
        let d2 = (x - cx).powi(2) + (v - cv).powi(2);
        (-d2 / lattice.width.powi(2)).exp()
    }

    /// Inputs inside and far outside `lattice`: each input swept across three times its span
    /// plus five widths, the other held at the origin, inside and outside.
    fn inputs(lattice: &RbfLattice, steps: usize) -> Vec<(f64, f64)> {
        let reach = |span: f64| 3.0 * span + 5.0 * lattice.width;
        let sweep = |span: f64| {
            (0..=steps).map(move |k| -reach(span) + 2.0 * reach(span) * k as f64 / steps as f64)
        };
        let (rx, rv) = (reach(lattice.x_span), reach(lattice.v_span));
        let mut inputs = Vec::new();
        for held in [0.0, 0.37, -1.0] {
            inputs.extend(sweep(lattice.x_span).map(|x| (x, held * rv)));
            inputs.extend(sweep(lattice.v_span).map(|v| (held * rx, v)));
        }
        inputs
    }

    /// The largest deviation of the recurrence from `exp` node by node, relative to the value
    /// and to `exp`'s own condition `max(1, |ln s|)` (an argument rounded by one ulp moves
    /// `s = exp(−a)` by `a` ulps), over [`inputs`] where the direct value is a normal number;
    /// and the plain relative deviation of the values above 10⁻⁶.
    fn recurrence_deviation(lattice: &RbfLattice) -> (f64, f64) {
        let network = lattice.network();
        let (mut conditioned, mut significant): (f64, f64) = (0.0, 0.0);
        for (x, v) in inputs(lattice, 1000) {
            let s = network.basis(x, v).to_vector();
            for (i, &value) in s.iter().enumerate().take(lattice.node_count()) {
                let direct = direct(lattice, i, x, v);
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
        (significant, conditioned)
    }

    #[test]
    fn gaussian_recurrence_agrees_with_direct_exponentials() {
        let default = RbfLattice::default();
        let sized = |nodes_per_axis| RbfLattice {
            nodes_per_axis,
            ..default
        };
        for lattice in [
            default,
            sized(10),
            sized(11),
            sized(MAX_NODES_PER_AXIS),
            sized(2),
            sized(1),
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
                nodes_per_axis: 21,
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
    fn dot_and_update_weights_agree_with_the_formula_node_by_node() {
        for n in [1, 5, 7, 11, MAX_NODES_PER_AXIS] {
            let lattice = RbfLattice {
                nodes_per_axis: n,
                ..RbfLattice::default()
            };
            let l = lattice.node_count();
            let weights =
                NodeVector::from_fn(|i, _| if i < l { (i as f64 * 0.37).sin() } else { 0.0 });
            for (x, v) in inputs(&lattice, 40) {
                let basis = lattice.basis(x, v);
                let s: Vec<f64> = (0..l).map(|i| direct(&lattice, i, x, v)).collect();
                let expected: f64 = (0..l).map(|i| weights[i] * s[i]).sum();
                let scale: f64 = s
                    .iter()
                    .map(|s| s.abs())
                    .sum::<f64>()
                    .max(f64::MIN_POSITIVE);
                let dot = basis.dot(&weights);
                let mut fused = Basis::EMPTY;
                let output = lattice.network().output_into(&mut fused, &weights, x, v);
                assert_eq!((fused, output.to_bits()), (basis, dot.to_bits()));
                assert!(
                    (dot - expected).abs() <= 1e-14 * scale,
                    "{n}x{n} at ({x}, {v}): {dot:e} vs {expected:e}"
                );

                // Each node visited once, with its own s_i (times the scale).
                let mut visited = NodeVector::zeros();
                basis.update_weights_scaled(&mut visited, 3.0, |w, s| *w += s + 1.0);
                for i in 0..MAX_NODES {
                    let want = if i < l { 3.0 * s[i] + 1.0 } else { 0.0 };
                    assert!(
                        (visited[i] - want).abs() <= 1e-14 * want.abs(),
                        "{n}x{n} node {i}: {} vs {want}",
                        visited[i]
                    );
                }
                let mut unscaled = NodeVector::zeros();
                basis.update_weights(&mut unscaled, |w, s| *w = s);
                assert_eq!(unscaled, basis.to_vector());
            }
        }
    }

    #[test]
    fn a_basis_written_over_another_lattices_keeps_nothing_of_it() {
        let sized = |nodes_per_axis| RbfLattice {
            nodes_per_axis,
            ..RbfLattice::default()
        };
        let (x, v) = (0.21, -3.4);
        for (before, after) in [(7, 5), (5, 7), (21, 1), (1, 21), (5, 5)] {
            let mut basis = sized(before).network().basis(-1.0, 6.0);
            sized(after).network().basis_into(&mut basis, x, v);
            assert_eq!(basis, sized(after).basis(x, v), "{before} then {after}");
            assert_eq!(basis.to_vector(), sized(after).basis(x, v).to_vector());
        }
    }

    #[test]
    fn non_finite_inputs_give_nan_or_zero_nodes_not_a_panic() {
        for n in [1, 2, 5, MAX_NODES_PER_AXIS] {
            let lattice = RbfLattice {
                nodes_per_axis: n,
                ..RbfLattice::default()
            };
            for (x, v) in [(f64::NAN, 0.3), (0.3, f64::NAN), (f64::NAN, f64::NAN)] {
                let s = lattice.basis(x, v).to_vector();
                assert!(
                    s.iter().take(n * n).all(|s| s.is_nan()),
                    "{n}x{n} at ({x}, {v})"
                );
            }
            for (x, v) in [
                (f64::INFINITY, 0.3),
                (0.3, f64::NEG_INFINITY),
                (1e300, -1e300),
            ] {
                let s = lattice.basis(x, v).to_vector();
                assert!(
                    s.iter().take(n * n).all(|&s| s == 0.0 || s.is_nan()),
                    "{n}x{n} at ({x}, {v})"
                );
            }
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
                    nodes_per_axis: MAX_NODES_PER_AXIS + 1,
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
