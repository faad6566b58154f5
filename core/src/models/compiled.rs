//! A model compiled from a model file: eq. (1) evaluated by a
//! [`Tape`], with exact derivatives (compiled into the
//! tape by symbolic differentiation on the host).
//!
//! Two forms:
//!
//! - **input-affine**: the tape gives `f(x)`, `G(x)` (eq. 1), `∂f/∂x`,
//!   `∂g_j/∂x`, and the parameter derivatives `∂f/∂θ`, `∂g_j/∂θ` that the
//!   exact learner's identification takes;
//! - **mechanical**: `M(q) q̈ + h(q, q̇) = B(q) u` with `x = [q; q̇]`, so that
//!   `f = [q̇; −M⁻¹ h]`, `G = [0; M⁻¹ B]`; the tape gives `M`, `h`, `B` and
//!   their derivatives, and the state Jacobian is
//!   `∂q̈/∂x_k = M⁻¹ (∂B/∂x_k u − ∂h/∂x_k − ∂M/∂x_k q̈)` (the same for `θ`).
//!   `M` is factorised by Cholesky at every evaluation: a mass matrix that is
//!   not positive definite at a state is [`Error::IndefiniteMassMatrix`].
//!
//! The tape's inputs are the state, every parameter of the table (in
//! table order) and the identified values. Its section 0 gives the input
//! bounds and the task from the parameters; section 1 what of the dynamics
//! does not depend on the state (run once when the parameters are loaded,
//! its values kept in their registers); sections 2–4 the dynamics, with
//! the state derivatives, with the parameter derivatives. [`Layout`] says where each
//! output is, for the compiler and for this module alike.
//!
//! The identified parameters `θ` are tape inputs of their own, after the
//! table's: the file's `[identify]` combinations of the table's parameters
//! (the base parameters in which the model is identifiable, as the
//! built-ins' `Identifiable`), or its physical parameters themselves. Their
//! values come from the table's by section 0; the exact learner replaces
//! them. It works at a fixed `P` ([`IDENTIFIED`]): entries past the
//! model's own count are zero columns of `∂f/∂θ`, which the
//! identification's eigen-decomposition drops.

use heapless::Vec;
use nalgebra::{SMatrix, SVector};

use crate::learn::identify::{Sensitivities, LANES};
use crate::learn::Identifiable;
use crate::limits::{MAX_INSTRUCTIONS, MAX_PARAMETERS, MAX_STATES};

use crate::model::ControlAffine;
use crate::tape::{Lanes, Tape, Workspace};
use crate::{Error, Real};
use core::cell::{RefCell, RefMut};

/// The `P` at which compiled models are identified.
pub const IDENTIFIED: usize = MAX_PARAMETERS;

/// How the tape's dynamics outputs make `ẋ`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Form {
    /// `ẋ = f(x) + G(x) u`.
    Affine,
    /// `M(q) q̈ + h = B u`, `x = [q; q̇]`.
    Mechanical,
}

/// Where each output of a compiled model's tape is. Matrices are stored
/// column-major; a derivative block holds one matrix per variable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Layout {
    /// The form.
    pub form: Form,
    /// States `N`.
    pub states: usize,
    /// Inputs `R`.
    pub inputs: usize,
    /// Identified parameters (the model's own count, not [`IDENTIFIED`]).
    pub identified: usize,
}

/// One block of outputs: `rows × cols` matrices, one per variable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Block {
    /// Offset of the first entry.
    pub offset: usize,
    /// Rows.
    pub rows: usize,
    /// Columns.
    pub cols: usize,
}

impl Block {
    /// The output index of entry `(i, j)` of the matrix of variable `k`.
    pub fn at(&self, k: usize, i: usize, j: usize) -> usize {
        self.offset + self.rows * self.cols * k + self.rows * j + i
    }
    fn size(&self, vars: usize) -> usize {
        self.rows * self.cols * vars
    }
}

impl Layout {
    /// Rows of the dynamics' blocks: `N` (affine) or `N / 2` (mechanical).
    pub fn rows(&self) -> usize {
        match self.form {
            Form::Affine => self.states,
            Form::Mechanical => self.states / 2,
        }
    }

    /// The task outputs: `u_min` (`R`), `u_max` (`R`), `x0` (`N`), `xf`
    /// (`N`), and the identified parameters' values `θ`.
    pub fn task(&self) -> [Block; 5] {
        let (n, r) = (self.states, self.inputs);
        let column = |offset, rows| Block {
            offset,
            rows,
            cols: 1,
        };
        [
            column(0, r),
            column(r, r),
            column(2 * r, n),
            column(2 * r + n, n),
            column(2 * r + 2 * n, self.identified),
        ]
    }

    /// The three dynamics matrices: `f`, `G` (affine) or `M`, `h`, `B`
    /// (mechanical; `f` and the last block unused in affine form).
    /// `vars` = 1 for the values, `N` for the state derivatives, the
    /// identified count for the parameter ones; `level` 1, 2, 3.
    pub fn dynamics(&self, level: usize) -> [Block; 3] {
        let rows = self.rows();
        let r = self.inputs;
        let shapes: [(usize, usize); 3] = match self.form {
            Form::Affine => [(rows, 1), (rows, r), (0, 0)],
            Form::Mechanical => [(rows, rows), (rows, 1), (rows, r)],
        };
        let vars = [1, self.states, self.identified];
        let mut offset = 2 * r + 2 * self.states + self.identified;
        let mut out = [Block {
            offset: 0,
            rows: 0,
            cols: 0,
        }; 3];
        for (l, &v) in vars.iter().enumerate() {
            for (b, &(rows, cols)) in shapes.iter().enumerate() {
                let block = Block { offset, rows, cols };
                offset += block.size(v);
                if l + 1 == level {
                    out[b] = block;
                }
            }
        }
        out
    }

    /// Every output.
    pub fn outputs(&self) -> usize {
        let last = self.dynamics(3);
        let vars = self.identified;
        last[2].offset + last[2].size(vars)
    }
}

/// A compiled model: plain data (it serialises), checked once by
/// [`Compiled::new`]. `I` is its tape's capacity of instructions
/// ([`Tape`]); the serialised form does not depend on it.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Compiled<const I: usize = MAX_INSTRUCTIONS> {
    tape: Tape<I>,
    form: Form,
    states: u8,
    inputs: u8,
    parameters: u8,
    /// Identified parameters `θ`: tape inputs after the table's, their
    /// values from the table's by section 0.
    identified: u8,
}

impl<const I: usize> Compiled<I> {
    /// Checks the pieces against each other: the tape's inputs are the
    /// states, the table's parameters and the identified ones, its outputs
    /// the [`Layout`]'s, it has the five sections, a mechanical model has
    /// an even number of states.
    pub fn new(
        tape: Tape<I>,
        form: Form,
        (states, inputs): (usize, usize),
        (parameters, identified): (usize, usize),
    ) -> Result<Self, Error> {
        if states == 0 || states > MAX_STATES {
            return Err(Error::Capacity {
                what: "model states",
                capacity: MAX_STATES,
            });
        }
        if inputs == 0 || inputs > crate::limits::MAX_INPUTS {
            return Err(Error::Capacity {
                what: "model inputs",
                capacity: crate::limits::MAX_INPUTS,
            });
        }
        if parameters > MAX_PARAMETERS || identified > IDENTIFIED {
            return Err(Error::Capacity {
                what: "model parameters",
                capacity: MAX_PARAMETERS,
            });
        }
        if form == Form::Mechanical && states % 2 != 0 {
            return Err(Error::InvalidSettings {
                reason: "a mechanical model has an even number of states",
            });
        }
        let layout = Layout {
            form,
            states,
            inputs,
            identified,
        };
        if tape.inputs() != states + parameters + identified
            || tape.outputs() != layout.outputs()
            || tape.sections() != 5
        {
            return Err(Error::InvalidSettings {
                reason: "the tape does not fit the model's dimensions",
            });
        }
        let tape = tape.checked()?;
        Ok(Self {
            tape,
            form,
            states: states as u8,
            inputs: inputs as u8,
            parameters: parameters as u8,
            identified: identified as u8,
        })
    }

    /// Re-checks a compiled model that arrived as data.
    pub fn checked(self) -> Result<Self, Error> {
        Self::new(
            self.tape,
            self.form,
            (usize::from(self.states), usize::from(self.inputs)),
            (usize::from(self.parameters), usize::from(self.identified)),
        )
    }

    /// The layout of the tape's outputs.
    pub fn layout(&self) -> Layout {
        Layout {
            form: self.form,
            states: usize::from(self.states),
            inputs: usize::from(self.inputs),
            identified: usize::from(self.identified),
        }
    }

    /// `(states, inputs)`.
    pub fn dimensions(&self) -> (usize, usize) {
        (usize::from(self.states), usize::from(self.inputs))
    }

    /// Number of parameters of the table.
    pub fn parameters(&self) -> usize {
        usize::from(self.parameters)
    }

    /// The tape.
    pub fn tape(&self) -> &Tape<I> {
        &self.tape
    }

    /// `(u_min, u_max, x0, xf, θ)` for these parameter values (section 0).
    #[allow(clippy::type_complexity)]
    pub fn task<T: Real>(
        &self,
        values: &[T],
    ) -> Result<
        (
            Vec<T, MAX_STATES>,
            Vec<T, MAX_STATES>,
            Vec<T, MAX_STATES>,
            Vec<T, MAX_STATES>,
            Vec<T, MAX_PARAMETERS>,
        ),
        Error,
    > {
        let (n, r) = self.dimensions();
        if values.len() != self.parameters() {
            return Err(Error::InvalidSettings {
                reason: "wrong number of parameter values for the model",
            });
        }
        let mut ws = Workspace::new();
        self.tape.load(&mut ws, n, values)?;
        self.tape.run((0, 0), &mut ws, "the task")?;
        let out = ws.outputs();
        let blocks = self.layout().task();
        fn take<T: Copy, const C: usize>(out: &[T], b: &Block) -> Vec<T, C> {
            let mut v = Vec::new();
            for i in 0..b.rows {
                let _ = v.push(out[b.at(0, i, 0)]); // rows ≤ C: checked in `new`
            }
            v
        }
        let _ = r;
        Ok((
            take(out, &blocks[0]),
            take(out, &blocks[1]),
            take(out, &blocks[2]),
            take(out, &blocks[3]),
            take(out, &blocks[4]),
        ))
    }
}

/// A [`Compiled`] model (of capacity `I`) with parameter values, at its
/// dimensions.
#[derive(Clone, Debug)]
pub struct CompiledModel<
    'a,
    T: Real,
    const N: usize,
    const R: usize,
    const I: usize = MAX_INSTRUCTIONS,
> {
    compiled: &'a Compiled<I>,
    values: Vec<T, MAX_PARAMETERS>,
    theta: Vec<T, MAX_PARAMETERS>,
    lower: SVector<T, R>,
    upper: SVector<T, R>,
    /// The dynamics' output blocks per level (values, state and parameter
    /// derivatives), from the layout once.
    blocks: [[Block; 3]; 3],
    /// Per derivative level (states, parameters) and block, bit `k` set
    /// when the tape stores some entry of the block's matrix for variable
    /// `k`: the others are zero (`∂M/∂x_k` is zero but for the angles `M`
    /// depends on), and the rates skip them.
    stored: [[u32; 3]; 2],
    /// The tape's registers, the parameters and identified values loaded
    /// once, and its outputs: no clearing per evaluation.
    ws: RefCell<Workspace<T>>,
}

impl<'a, T: Real, const N: usize, const R: usize, const I: usize> CompiledModel<'a, T, N, R, I> {
    /// The model with these parameter values (every value of the table,
    /// in order; the caller has checked them against the table). The input
    /// bounds are evaluated here and checked (`u_min < u_max`, finite).
    pub fn new(compiled: &'a Compiled<I>, values: &[T]) -> Result<Self, Error> {
        if compiled.dimensions() != (N, R) {
            return Err(Error::InvalidSettings {
                reason: "the compiled model has other dimensions",
            });
        }
        let (lo, hi, _, _, theta) = compiled.task(values)?;
        let layout = compiled.layout();
        let blocks = [layout.dynamics(1), layout.dynamics(2), layout.dynamics(3)];
        let mut stored = [[0u32; 3]; 2];
        let vars = [N, layout.identified];
        for i in compiled.tape.instructions() {
            if i.op != crate::tape::Op::Store {
                continue;
            }
            let out = usize::from(i.dst);
            for (level, masks) in stored.iter_mut().enumerate() {
                for (b, mask) in blocks[level + 1].iter().zip(masks.iter_mut()) {
                    let size = b.rows * b.cols;
                    if size > 0 && out >= b.offset && out < b.offset + size * vars[level] {
                        // vars ≤ MAX_PARAMETERS < 32 (checked in `Compiled::new`)
                        *mask |= 1 << ((out - b.offset) / size);
                    }
                }
            }
        }
        let model = Self {
            compiled,
            values: Vec::from_slice(values).map_err(|_| Error::Capacity {
                what: "model parameters",
                capacity: MAX_PARAMETERS,
            })?,
            theta,
            lower: SVector::from_column_slice(&lo),
            upper: SVector::from_column_slice(&hi),
            blocks,
            stored,
            ws: RefCell::new(Workspace::new()),
        };
        crate::model::validate_bounds(&(model.lower, model.upper))?;
        model.load_parameters()?;
        Ok(model)
    }

    /// The compiled model.
    pub fn compiled(&self) -> &'a Compiled<I> {
        self.compiled
    }

    /// Loads the parameters and identified values into the workspace.
    fn load_parameters(&self) -> Result<(), Error> {
        let mut ws = self.ws.borrow_mut();
        let tape = &self.compiled.tape;
        tape.load(&mut ws, N, &self.values)?;
        tape.load(&mut ws, N + self.values.len(), &self.theta)?;
        tape.run((1, 1), &mut ws, "the model's parameter terms")
    }

    /// Runs the dynamics up to `level` at `x`.
    fn eval(&self, x: &SVector<T, N>, level: usize) -> Result<RefMut<'_, Workspace<T>>, Error> {
        let mut ws = self.ws.borrow_mut();
        self.compiled.tape.load(&mut ws, 0, x.as_slice())?;
        self.compiled
            .tape
            .run((2, level + 1), &mut ws, "the model's dynamics")?;
        Ok(ws)
    }

    /// `ẋ` from one evaluation and, for `level` 2 or 3, its derivatives
    /// with respect to the states (level 2) and also the identified
    /// parameters (level 3): column `k` of level `l` into `d(l, k)`. One
    /// factorisation of `M` serves them all.
    fn rates(
        &self,
        o: &[T],
        (x, u): (&SVector<T, N>, &SVector<T, R>),
        level: usize,
        mut d: impl FnMut(usize, usize, &SVector<T, N>),
    ) -> Result<SVector<T, N>, Error> {
        let layout = self.compiled.layout();
        let value = self.blocks[0];
        let levels = 2..=level.min(3);
        let vars = |l: usize| if l == 2 { N } else { layout.identified };
        match layout.form {
            Form::Affine => {
                let (f, g) = (value[0], value[1]);
                let rate = SVector::<T, N>::from_fn(|i, _| {
                    (0..R).fold(o[f.at(0, i, 0)], |s, j| s + o[g.at(0, i, j)] * u[j])
                });
                for l in levels {
                    let deriv = self.blocks[l - 1];
                    for k in 0..vars(l) {
                        let col = SVector::<T, N>::from_fn(|i, _| {
                            (0..R).fold(o[deriv[0].at(k, i, 0)], |s, j| {
                                s + o[deriv[1].at(k, i, j)] * u[j]
                            })
                        });
                        d(l, k, &col);
                    }
                }
                Ok(rate)
            }
            Form::Mechanical => {
                let n = N / 2;
                let chol = Cholesky::new(n, |a, b| o[value[0].at(0, a, b)])?;
                // q̈ = M⁻¹ (B u − h)
                let mut acc = [T::zero(); MAX_STATES / 2];
                for (a, v) in acc.iter_mut().enumerate().take(n) {
                    *v = (0..R).fold(-o[value[1].at(0, a, 0)], |s, j| {
                        s + o[value[2].at(0, a, j)] * u[j]
                    });
                }
                chol.solve(n, &mut acc);
                let rate =
                    SVector::<T, N>::from_fn(|i, _| if i < n { x[n + i] } else { acc[i - n] });
                for l in levels {
                    let deriv = self.blocks[l - 1];
                    let [m_k, h_k, b_k] = self.stored[l - 2];
                    for k in 0..vars(l) {
                        // ∂q̈/∂v = M⁻¹ (∂B/∂v u − ∂h/∂v − ∂M/∂v q̈), with
                        // the terms the tape never stores left out (zero).
                        let bit = 1u32 << k;
                        let mut rhs = [T::zero(); MAX_STATES / 2];
                        if (m_k | h_k | b_k) & bit != 0 {
                            let (m, h, b) = (
                                &o[deriv[0].at(k, 0, 0)..][..n * n],
                                &o[deriv[1].at(k, 0, 0)..][..n],
                                &o[deriv[2].at(k, 0, 0)..][..n * R],
                            );
                            for (a, v) in rhs.iter_mut().enumerate().take(n) {
                                let mut s = if h_k & bit != 0 { -h[a] } else { -T::zero() };
                                if b_k & bit != 0 {
                                    for j in 0..R {
                                        s += b[n * j + a] * u[j];
                                    }
                                }
                                if m_k & bit != 0 {
                                    for (c, qc) in acc.iter().enumerate().take(n) {
                                        s -= m[n * c + a] * *qc;
                                    }
                                }
                                *v = s;
                            }
                            chol.solve_fast(n, &mut rhs);
                        }
                        let col = SVector::<T, N>::from_fn(|i, _| {
                            if i < n {
                                // ∂q̇_i/∂x_k (zero for the parameters)
                                if l == 2 && k == n + i {
                                    T::one()
                                } else {
                                    T::zero()
                                }
                            } else {
                                rhs[i - n]
                            }
                        });
                        d(l, k, &col);
                    }
                }
                Ok(rate)
            }
        }
    }
}

/// `M = L Lᵀ` of a small symmetric matrix (at most `MAX_STATES / 2`).
struct Cholesky<T> {
    l: [[T; MAX_STATES / 2]; MAX_STATES / 2],
    /// `1 / L_ii`, by which the derivatives' solves multiply (one per
    /// state and parameter column: their chained divisions took a sixth of
    /// an exact-learner update). `ẋ` itself and `G` divide, so that
    /// trajectories round as the compiled models' do.
    inverse: [T; MAX_STATES / 2],
}

// Index loops: the textbook recurrences, clearer than iterator chains.
#[allow(clippy::needless_range_loop)]
impl<T: Real> Cholesky<T> {
    fn new(n: usize, m: impl Fn(usize, usize) -> T) -> Result<Self, Error> {
        let mut l = [[T::zero(); MAX_STATES / 2]; MAX_STATES / 2];
        let mut inverse = [T::zero(); MAX_STATES / 2];
        for j in 0..n {
            let mut d = m(j, j);
            for k in 0..j {
                d -= l[j][k] * l[j][k];
            }
            // Relative to the diagonal: a nearly singular M would only give
            // accelerations the integrator cannot follow.
            let positive = d.is_finite() && d > T::c(1e-12) * m(j, j).abs();
            if !positive {
                return Err(Error::IndefiniteMassMatrix);
            }
            let d = d.sqrt();
            l[j][j] = d;
            inverse[j] = T::one() / d;
            for i in j + 1..n {
                let mut s = m(i, j);
                for k in 0..j {
                    s -= l[i][k] * l[j][k];
                }
                l[i][j] = s / d;
            }
        }
        Ok(Self { l, inverse })
    }

    /// `v ← M⁻¹ v`.
    fn solve(&self, n: usize, v: &mut [T; MAX_STATES / 2]) {
        self.substitute(n, v, |s, i| s / self.l[i][i]);
    }

    /// `v ← M⁻¹ v` within rounding, by multiplications (for derivatives).
    fn solve_fast(&self, n: usize, v: &mut [T; MAX_STATES / 2]) {
        self.substitute(n, v, |s, i| s * self.inverse[i]);
    }

    /// Forward and back substitution, `divide(s, i)` for `s / L_ii`.
    #[inline(always)]
    fn substitute(&self, n: usize, v: &mut [T; MAX_STATES / 2], divide: impl Fn(T, usize) -> T) {
        for i in 0..n {
            let mut s = v[i];
            for k in 0..i {
                s -= self.l[i][k] * v[k];
            }
            v[i] = divide(s, i);
        }
        for i in (0..n).rev() {
            let mut s = v[i];
            for k in i + 1..n {
                s -= self.l[k][i] * v[k];
            }
            v[i] = divide(s, i);
        }
    }
}

impl<T: Real, const N: usize, const R: usize, const I: usize> ControlAffine<T, N, R>
    for CompiledModel<'_, T, N, R, I>
{
    fn drift(&self, x: &SVector<T, N>) -> Result<SVector<T, N>, Error> {
        let o = self.eval(x, 1)?;
        self.rates(o.outputs(), (x, &SVector::zeros()), 1, |_, _, _| {})
    }

    fn input_matrix(&self, x: &SVector<T, N>) -> Result<SMatrix<T, N, R>, Error> {
        let ws = self.eval(x, 1)?;
        let o = ws.outputs();
        let layout = self.compiled.layout();
        let value = self.blocks[0];
        let mut g = SMatrix::<T, N, R>::zeros();
        match layout.form {
            Form::Affine => {
                for j in 0..R {
                    for i in 0..N {
                        g[(i, j)] = o[value[1].at(0, i, j)];
                    }
                }
            }
            Form::Mechanical => {
                let n = N / 2;
                let chol = Cholesky::new(n, |a, b| o[value[0].at(0, a, b)])?;
                for j in 0..R {
                    let mut col = [T::zero(); MAX_STATES / 2];
                    for (a, v) in col.iter_mut().enumerate().take(n) {
                        *v = o[value[2].at(0, a, j)];
                    }
                    chol.solve(n, &mut col);
                    for a in 0..n {
                        g[(n + a, j)] = col[a];
                    }
                }
            }
        }
        Ok(g)
    }

    fn jacobian(&self, x: &SVector<T, N>, u: &SVector<T, R>) -> Result<SMatrix<T, N, N>, Error> {
        Ok(self.dynamics_and_jacobian(x, u)?.1)
    }

    fn input_bounds(&self) -> (SVector<T, R>, SVector<T, R>) {
        (self.lower, self.upper)
    }

    fn dynamics(&self, x: &SVector<T, N>, u: &SVector<T, R>) -> Result<SVector<T, N>, Error> {
        let o = self.eval(x, 1)?;
        self.rates(o.outputs(), (x, u), 1, |_, _, _| {})
    }

    fn dynamics_and_jacobian(
        &self,
        x: &SVector<T, N>,
        u: &SVector<T, R>,
    ) -> Result<(SVector<T, N>, SMatrix<T, N, N>), Error> {
        let mut jac = SMatrix::<T, N, N>::zeros();
        let o = self.eval(x, 2)?;
        let rate = self.rates(o.outputs(), (x, u), 2, |_, k, col| jac.set_column(k, col))?;
        Ok((rate, jac))
    }
}

impl<const N: usize, const R: usize> Identifiable<N, R, IDENTIFIED>
    for CompiledModel<'_, f64, N, R>
{
    fn parameters(&self) -> [f64; IDENTIFIED] {
        let mut theta = [0.0; IDENTIFIED];
        theta[..self.theta.len()].copy_from_slice(&self.theta);
        theta
    }

    /// The identified values are combinations of the table's (a file's
    /// `[identify]`): no table bound applies to them; a value that makes
    /// the mass matrix indefinite is refused where it is evaluated.
    fn with_parameters(&self, theta: &[f64; IDENTIFIED]) -> Result<Self, Error> {
        let used = &theta[..self.theta.len()];
        if used.iter().any(|t| !t.is_finite()) {
            return Err(Error::NonFinite {
                what: "identified parameters",
            });
        }
        let mut model = self.clone();
        model.theta.copy_from_slice(used);
        model.load_parameters()?;
        Ok(model)
    }

    /// The file's own count: the identification skips the padding.
    fn identified(&self) -> usize {
        self.theta.len()
    }

    /// The tape run at [`LANES`] points at once ([`Tape::run_lanes`]).
    fn batched<Out>(
        &self,
        work: impl FnOnce(&mut dyn Sensitivities<N, R, IDENTIFIED>) -> Out,
    ) -> Out {
        let lanes = Lanes::from_workspace(&self.ws.borrow());
        work(&mut InLanes { model: self, lanes })
    }

    fn parameter_sensitivity(
        &self,
        x: &SVector<f64, N>,
        u: &SVector<f64, R>,
    ) -> Option<
        Result<
            (
                SVector<f64, N>,
                SMatrix<f64, N, N>,
                SMatrix<f64, N, IDENTIFIED>,
            ),
            Error,
        >,
    > {
        let mut jac = SMatrix::<f64, N, N>::zeros();
        let mut sens = SMatrix::<f64, N, IDENTIFIED>::zeros();
        let rate = self.parameter_sensitivity_into(x, u, &mut jac, &mut sens)?;
        Some(rate.map(|rate| (rate, jac, sens)))
    }

    /// Writes the model's own columns of `jp` only.
    fn parameter_sensitivity_into(
        &self,
        x: &SVector<f64, N>,
        u: &SVector<f64, R>,
        jx: &mut SMatrix<f64, N, N>,
        jp: &mut SMatrix<f64, N, IDENTIFIED>,
    ) -> Option<Result<SVector<f64, N>, Error>> {
        let o = match self.eval(x, 3) {
            Ok(o) => o,
            Err(e) => return Some(Err(e)),
        };
        Some(self.rates(o.outputs(), (x, u), 3, |l, k, col| {
            if l == 2 {
                jx.set_column(k, col);
            } else {
                jp.set_column(k, col);
            }
        }))
    }
}

/// A compiled model's [`Sensitivities`]: its workspace copied into
/// [`LANES`] lanes (the parameters and their terms loaded).
struct InLanes<'m, 'a, const N: usize, const R: usize> {
    model: &'m CompiledModel<'a, f64, N, R>,
    lanes: Lanes<f64, LANES>,
}

impl<const N: usize, const R: usize> Sensitivities<N, R, IDENTIFIED> for InLanes<'_, '_, N, R> {
    fn evaluate(
        &mut self,
        (x, u): (&[SVector<f64, N>; LANES], &[SVector<f64, R>; LANES]),
        active: usize,
        jx: &mut [SMatrix<f64, N, N>; LANES],
        jp: &mut [SMatrix<f64, N, IDENTIFIED>; LANES],
    ) -> Result<[SVector<f64, N>; LANES], Error> {
        let tape = &self.model.compiled.tape;
        for (l, x) in x.iter().enumerate() {
            self.lanes.load(tape, l, 0, x.as_slice())?;
        }
        tape.run_lanes((2, 4), &mut self.lanes, "the model's dynamics")?;
        let mut rates = [SVector::zeros(); LANES];
        for l in 0..active.min(LANES) {
            let lanes = &self.lanes;
            let (jx, jp) = (&mut jx[l], &mut jp[l]);
            rates[l] = self
                .model
                .rates(lanes.outputs(l), (&x[l], &u[l]), 3, |v, k, col| {
                    if v == 2 {
                        jx.set_column(k, col);
                    } else {
                        jp.set_column(k, col);
                    }
                })?;
        }
        Ok(rates)
    }
}
