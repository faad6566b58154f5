//! The cart-pole: a pole on a pivot on a cart that a bounded force drives
//! along a frictionless rail; the task is the swing-up.
//!
//! State `x = [x, θ, ẋ, θ̇]`: the cart's position and the pole's angle,
//! measured from the DOWNWARD vertical (`θ = 0` hangs down, `θ = π` is
//! upright). One input, the force `u` on the cart, `|u| ≤ u_max`. With the
//! cart mass `mc`, the pole mass `mp`, the distance `l` from the pivot to
//! the pole's centre of mass and the pole's inertia `j` about its centre of
//! mass, the frictionless equations of motion are
//!
//! ```text
//! (mc + mp) ẍ + mp l cos θ θ̈ − mp l sin θ θ̇² = u
//! mp l cos θ ẍ + (mp l² + j) θ̈ + mp g l sin θ = 0
//! ```
//!
//! They depend on four combinations only, `a = mc + mp`, `b = mp l`,
//! `c = mp l² + j`, `d = mp g l`: with `q = [x, θ]`,
//! `M(θ) q̈ = r(θ, θ̇, u)` where
//!
//! ```text
//! M = [a, b cos θ; b cos θ, c]      r = [u + b sin θ θ̇², −d sin θ]
//! ```
//!
//! and `det M = a c − b² cos² θ ≥ a c − b² = mc mp l² + (mc + mp) j`,
//! positive for every admissible parameter set; [`CartPole::new`] demands
//! `a c − b² > 10⁻⁹ a c` so that the closed-form inverse
//! `M⁻¹ = [c, −b cos θ; −b cos θ, a] / det M` never loses every digit.
//! In the input-affine form of eq. (1), `f(x) = [ẋ, θ̇, M⁻¹ [b sin θ θ̇²,
//! −d sin θ]]` and `g(x) = [0, 0, M⁻¹ [1, 0]ᵀ]`.
//!
//! The state Jacobian is analytic: nothing depends on `x` or `ẋ`, and
//!
//! ```text
//! ∂q̈/∂θ  = M⁻¹ (∂r/∂θ − ∂M/∂θ q̈) = M⁻¹ [b cos θ θ̇² + b sin θ θ̈, −d cos θ + b sin θ ẍ]
//! ∂q̈/∂θ̇ = M⁻¹ ∂r/∂θ̇            = M⁻¹ [2 b sin θ θ̇, 0]
//! ```
//!
//! The exact learner identifies `[a, b, c, d]` (the force is in newtons, so
//! no common scale of the four is free: all four are identifiable).
//!
//! Defaults ([`CartPoleParams::nominal`], the registry's table): a 1 kg cart
//! and a 0.5 kg uniform rod 4 m long pivoted at its end (`l = 2 m`,
//! `j = mp (2l)²/12 = 2/3 kg m²`), `g = 9.81 m/s²`, `u_max = 8 N`. The long
//! pole keeps the motion slow against the learner's 0.01 s sample period
//! (its identification and terminal estimate integrate the samples by
//! RK4); the swing-up from hanging at rest to upright at rest, the cart back
//! where it started, pumps twice: the verified optimum from the default
//! guess ([`GUESS`]) is `tf = 4.706254 s` with 5 intervals (4 switches),
//! `[−0.4537, 1.2232, −1.5054, 1.1300, −0.3941]`.

use nalgebra::{SMatrix, SVector};

use crate::family::{Family, Parameter};
use crate::learn::Identifiable;
use crate::model::ControlAffine;
use crate::schedule::Schedule;
use crate::{Error, Real};

/// Physical parameters of the cart-pole (SI units).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CartPoleParams {
    /// Cart mass (kg).
    pub mc: f64,
    /// Pole mass (kg).
    pub mp: f64,
    /// Distance from the pivot to the pole's centre of mass (m).
    pub l: f64,
    /// The pole's moment of inertia about its centre of mass (kg m²).
    pub j: f64,
    /// Gravitational acceleration (m/s²).
    pub g: f64,
    /// Force bound: `|u| ≤ u_max` (N).
    pub u_max: f64,
}

impl CartPoleParams {
    /// The defaults (see the module docs): `mc = 1, mp = 0.5, l = 2,
    /// j = 2/3, g = 9.81, u_max = 8`.
    pub const fn nominal() -> Self {
        Self {
            mc: 1.0,
            mp: 0.5,
            l: 2.0,
            j: 0.5 * 16.0 / 12.0,
            g: 9.81,
            u_max: 8.0,
        }
    }

    /// From the first six values of a registry table, in the order
    /// `mc, mp, l, j, g, u_max`.
    pub fn from_values(values: &[f64]) -> Result<Self, Error> {
        match values {
            [mc, mp, l, j, g, u_max, ..] => Ok(Self {
                mc: *mc,
                mp: *mp,
                l: *l,
                j: *j,
                g: *g,
                u_max: *u_max,
            }),
            _ => Err(Error::InvalidSettings {
                reason: "cart-pole: six parameter values (mc, mp, l, j, g, u_max)",
            }),
        }
    }
}

impl Default for CartPoleParams {
    fn default() -> Self {
        Self::nominal()
    }
}

/// The largest magnitude of any cart-pole parameter (SI units).
pub const MAX_PARAMETER: f64 = 1e6;

/// `det M` must exceed this fraction of `a c` for every `θ`.
const DET_MARGIN: f64 = 1e-9;

fn invalid(name: &'static str, reason: &'static str) -> Error {
    Error::InvalidParameter { name, reason }
}

/// The cart-pole plant: 4 states, 1 input (the force on the cart).
///
/// Holds the validated parameters and the four combinations the dynamics
/// depend on, in the scalar type `T`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CartPole<T: Real> {
    params: CartPoleParams,
    /// `mc + mp`.
    a: T,
    /// `mp l`.
    b: T,
    /// `mp l² + j`.
    c: T,
    /// `mp g l`.
    d: T,
    u_max: T,
}

/// The quantities shared by the right side and its Jacobian.
struct Solved<T> {
    /// `sin θ`, `cos θ`.
    s: T,
    co: T,
    /// `b cos θ`, the off-diagonal entry of `M`.
    m12: T,
    /// `1 / det M`.
    inv_det: T,
    /// `ẍ`, `θ̈`.
    xdd: T,
    thdd: T,
}

/// Refuses combinations whose mass matrix is not positive definite for
/// every `θ` (with the relative margin of the module docs).
fn check_mass_matrix(a: f64, b: f64, c: f64) -> Result<(), Error> {
    let det_min = a * c - b * b;
    // Written so that NaN from overflowing products is refused too.
    if a > 0.0 && c > 0.0 && det_min.is_finite() && det_min > DET_MARGIN * a * c {
        Ok(())
    } else {
        Err(Error::SingularMassMatrix)
    }
}

impl<T: Real> CartPole<T> {
    /// Validates the parameters and builds the model.
    ///
    /// Refuses non-finite values, magnitudes above [`MAX_PARAMETER`],
    /// `mc, mp, l, u_max ≤ 0` and `j, g < 0` with
    /// [`Error::InvalidParameter`], and a mass matrix whose determinant can
    /// come within `10⁻⁹ a c` of zero (a cart far lighter than its pole with
    /// `j = 0`) with [`Error::SingularMassMatrix`].
    pub fn new(params: CartPoleParams) -> Result<Self, Error> {
        let p = params;
        let all = [
            ("mc", p.mc),
            ("mp", p.mp),
            ("l", p.l),
            ("j", p.j),
            ("g", p.g),
            ("u_max", p.u_max),
        ];
        for (name, v) in all {
            if !v.is_finite() {
                return Err(invalid(name, "must be finite"));
            }
            if v.abs() > MAX_PARAMETER {
                return Err(invalid(name, "must be at most 1e6 in magnitude"));
            }
        }
        for (name, v) in [("mc", p.mc), ("mp", p.mp), ("l", p.l), ("u_max", p.u_max)] {
            if v <= 0.0 {
                return Err(invalid(name, "must be positive"));
            }
        }
        for (name, v) in [("j", p.j), ("g", p.g)] {
            if v < 0.0 {
                return Err(invalid(name, "must be non-negative"));
            }
        }
        let a = p.mc + p.mp;
        let b = p.mp * p.l;
        let c = p.mp * p.l * p.l + p.j;
        check_mass_matrix(a, b, c)?;
        Ok(Self {
            params,
            a: T::c(a),
            b: T::c(b),
            c: T::c(c),
            d: T::c(p.mp * p.g * p.l),
            u_max: T::c(p.u_max),
        })
    }

    /// The parameters the model was built from (for a model built from
    /// identified combinations, those of the model it was derived from).
    pub fn params(&self) -> CartPoleParams {
        self.params
    }

    /// Mass matrix, its inverse determinant and `q̈` at force `u`.
    #[inline(always)]
    fn solve(&self, x: &SVector<T, 4>, u: T) -> Solved<T> {
        let w = x[3];
        let (s, co) = x[1].sincos();
        let m12 = self.b * co;
        let inv_det = T::one() / (self.a * self.c - m12 * m12);
        let r1 = u + self.b * s * w * w;
        let r2 = -self.d * s;
        Solved {
            s,
            co,
            m12,
            inv_det,
            xdd: (self.c * r1 - m12 * r2) * inv_det,
            thdd: (self.a * r2 - m12 * r1) * inv_det,
        }
    }

    /// `M⁻¹ v`.
    #[inline(always)]
    fn apply(&self, s: &Solved<T>, v1: T, v2: T) -> (T, T) {
        (
            (self.c * v1 - s.m12 * v2) * s.inv_det,
            (self.a * v2 - s.m12 * v1) * s.inv_det,
        )
    }

    #[inline(always)]
    fn jacobian_from(&self, x: &SVector<T, 4>, s: &Solved<T>) -> SMatrix<T, 4, 4> {
        let w = x[3];
        let bs = self.b * s.s;
        // ∂r/∂θ − ∂M/∂θ q̈, with ∂M/∂θ = −b sin θ [0 1; 1 0].
        let (t1, t2) = self.apply(
            s,
            self.b * s.co * w * w + bs * s.thdd,
            -self.d * s.co + bs * s.xdd,
        );
        // ∂r/∂θ̇.
        let (w1, w2) = self.apply(s, T::c(2.0) * bs * w, T::zero());
        let (o, l) = (T::zero(), T::one());
        SMatrix::<T, 4, 4>::new(
            o, o, l, o, //
            o, o, o, l, //
            o, t1, o, w1, //
            o, t2, o, w2,
        )
    }
}

impl<T: Real> ControlAffine<T, 4, 1> for CartPole<T> {
    fn drift(&self, x: &SVector<T, 4>) -> Result<SVector<T, 4>, Error> {
        let s = self.solve(x, T::zero());
        Ok(SVector::<T, 4>::new(x[2], x[3], s.xdd, s.thdd))
    }

    fn input_matrix(&self, x: &SVector<T, 4>) -> Result<SMatrix<T, 4, 1>, Error> {
        let m12 = self.b * x[1].sincos().1;
        let inv_det = T::one() / (self.a * self.c - m12 * m12);
        Ok(SMatrix::<T, 4, 1>::new(
            T::zero(),
            T::zero(),
            self.c * inv_det,
            -m12 * inv_det,
        ))
    }

    fn jacobian(&self, x: &SVector<T, 4>, u: &SVector<T, 1>) -> Result<SMatrix<T, 4, 4>, Error> {
        let s = self.solve(x, u[0]);
        Ok(self.jacobian_from(x, &s))
    }

    fn input_bounds(&self) -> (SVector<T, 1>, SVector<T, 1>) {
        (
            SVector::<T, 1>::new(-self.u_max),
            SVector::<T, 1>::new(self.u_max),
        )
    }

    #[inline]
    fn dynamics(&self, x: &SVector<T, 4>, u: &SVector<T, 1>) -> Result<SVector<T, 4>, Error> {
        let s = self.solve(x, u[0]);
        Ok(SVector::<T, 4>::new(x[2], x[3], s.xdd, s.thdd))
    }

    #[inline]
    fn dynamics_and_jacobian(
        &self,
        x: &SVector<T, 4>,
        u: &SVector<T, 1>,
    ) -> Result<(SVector<T, 4>, SMatrix<T, 4, 4>), Error> {
        let s = self.solve(x, u[0]);
        let xdot = SVector::<T, 4>::new(x[2], x[3], s.xdd, s.thdd);
        Ok((xdot, self.jacobian_from(x, &s)))
    }
}

/// The identified combinations `θ = [a, b, c, d] = [mc + mp, mp l,
/// mp l² + j, mp g l]`: the dynamics depend on nothing else, and on all
/// four (the force is in newtons).
impl Identifiable<4, 1, 4> for CartPole<f64> {
    fn parameters(&self) -> [f64; 4] {
        [self.a, self.b, self.c, self.d]
    }

    /// Refuses non-finite combinations with [`Error::InvalidParameter`]
    /// and a mass matrix that is not positive definite for every `θ`
    /// (`a ≤ 0`, `c ≤ 0` or `a c − b² ≤ 10⁻⁹ a c`) with
    /// [`Error::SingularMassMatrix`].
    fn with_parameters(&self, theta: &[f64; 4]) -> Result<Self, Error> {
        let [a, b, c, d] = *theta;
        for (name, v) in [("mc+mp", a), ("mp l", b), ("mp l²+j", c), ("mp g l", d)] {
            if !v.is_finite() {
                return Err(invalid(name, "must be finite"));
            }
        }
        check_mass_matrix(a, b, c)?;
        Ok(Self {
            a,
            b,
            c,
            d,
            ..*self
        })
    }

    /// `∂q̈/∂θ = M⁻¹ (∂r/∂θ − ∂M/∂θ q̈)`; `M` and `r` are linear in `θ`:
    /// `∂M/∂a = [1 0; 0 0]`, `∂M/∂b = cos θ [0 1; 1 0]`, `∂M/∂c = [0 0; 0 1]`,
    /// `∂r/∂b = [sin θ θ̇², 0]`, `∂r/∂d = [0, −sin θ]`.
    fn parameter_sensitivity(
        &self,
        x: &SVector<f64, 4>,
        u: &SVector<f64, 1>,
    ) -> Option<Result<(SVector<f64, 4>, SMatrix<f64, 4, 4>, SMatrix<f64, 4, 4>), Error>> {
        let s = self.solve(x, u[0]);
        let w = x[3];
        let columns = [
            self.apply(&s, -s.xdd, 0.0),
            self.apply(&s, s.s * w * w - s.co * s.thdd, -s.co * s.xdd),
            self.apply(&s, 0.0, -s.thdd),
            self.apply(&s, 0.0, -s.s),
        ];
        let mut jp = SMatrix::<f64, 4, 4>::zeros();
        for (p, (d1, d2)) in columns.into_iter().enumerate() {
            jp[(2, p)] = d1;
            jp[(3, p)] = d2;
        }
        let xdot = SVector::<f64, 4>::new(x[2], x[3], s.xdd, s.thdd);
        Some(Ok((xdot, self.jacobian_from(x, &s), jp)))
    }
}

/// The swing-up's initial state: hanging at rest, `[0, 0, 0, 0]`.
pub fn x0<T: Real>() -> SVector<T, 4> {
    SVector::<T, 4>::zeros()
}

/// The swing-up's target: upright at rest, the cart back at the origin,
/// `[0, π, 0, 0]`.
pub fn xf<T: Real>() -> SVector<T, 4> {
    SVector::<T, 4>::new(T::zero(), T::pi(), T::zero(), T::zero())
}

/// The default guess's signed intervals (s) for the defaults: the
/// optimum's pattern (`− + − + −`, four switches), rounded to about 0.05 s.
pub const GUESS: [f64; 5] = [-0.45, 1.2, -1.5, 1.15, -0.4];

/// The small-swing half period of the pole on its free cart,
/// `π √((c − b²/a) / d)` (s); `None` without gravity.
pub fn half_period(params: &CartPoleParams) -> Result<Option<f64>, Error> {
    let m = CartPole::<f64>::new(*params)?;
    Ok((m.d > 0.0).then(|| core::f64::consts::PI * libm::sqrt((m.c - m.b * m.b / m.a) / m.d)))
}

/// The cold-start swing-up guess: [`GUESS`] with its durations scaled by
/// the ratio of the pole's [`half_period`] to the defaults'.
pub fn swing_up_guess<const K: usize>(params: &CartPoleParams) -> Result<Schedule<K>, Error> {
    let nominal = half_period(&CartPoleParams::nominal())?.unwrap_or(1.0);
    let h = half_period(params)?.ok_or(invalid("g", "a swing-up needs gravity"))?;
    Schedule::from_signed(&GUESS.map(|v| v * h / nominal))
}

/// The cart-pole swing-up in the registry.
impl Family<4, 1, 4> for CartPole<f64> {
    const NAME: &'static str = "cart-pole";
    const SUMMARY: &'static str =
        "pole on a cart driven by a bounded force (frictionless); swing-up from hanging to upright";
    const STATES: &'static [&'static str] = &["x (m)", "θ (rad)", "ẋ (m/s)", "θ̇ (rad/s)"];
    const PARAMETERS: &'static [Parameter] = &[
        Parameter::positive("mc", "kg", "cart mass", CartPoleParams::nominal().mc),
        Parameter::positive("mp", "kg", "pole mass", CartPoleParams::nominal().mp),
        Parameter::positive(
            "l",
            "m",
            "pivot to the pole's centre of mass",
            CartPoleParams::nominal().l,
        ),
        Parameter::positive(
            "j",
            "kg m²",
            "pole's inertia about its centre of mass",
            CartPoleParams::nominal().j,
        )
        .within(0.0, 1e6),
        Parameter::positive(
            "g",
            "m/s²",
            "gravitational acceleration",
            CartPoleParams::nominal().g,
        )
        .within(0.0, 1e3),
        Parameter::bound(
            "u_max",
            "N",
            "force bound |u| ≤ u_max",
            CartPoleParams::nominal().u_max,
        ),
    ];
    /// The pole 30 % heavier (`mp = 0.65 kg`; its inertia stays).
    const PLANT_MISMATCH: &'static [(&'static str, f64)] = &[("mp", 0.65)];

    fn build(values: &[f64]) -> Result<Self, Error> {
        Self::new(CartPoleParams::from_values(values)?)
    }

    fn task(_values: &[f64]) -> (SVector<f64, 4>, SVector<f64, 4>) {
        (x0(), xf())
    }

    fn guess<const K: usize>(values: &[f64]) -> Result<Schedule<K>, Error> {
        swing_up_guess(&CartPoleParams::from_values(values)?)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::models::testing;
    use proptest::prelude::*;

    type V4 = SVector<f64, 4>;
    type V1 = SVector<f64, 1>;

    pub(crate) fn params_strategy() -> impl Strategy<Value = CartPoleParams> {
        (
            (0.1f64..5.0, 0.05f64..5.0, 0.05f64..2.0),
            (0.0f64..1.0, 0.0f64..20.0, 0.5f64..20.0),
        )
            .prop_map(|((mc, mp, l), (jf, g, u_max))| CartPoleParams {
                mc,
                mp,
                l,
                // From none to a rod's worth and more.
                j: jf * mp * l * l,
                g,
                u_max,
            })
    }

    pub(crate) fn state_strategy() -> impl Strategy<Value = V4> {
        (-5.0f64..5.0, -7.0f64..7.0, -5.0f64..5.0, -8.0f64..8.0)
            .prop_map(|(a, b, c, d)| V4::new(a, b, c, d))
    }

    /// Total energy from the Cartesian kinematics of the cart and of the
    /// pole's centre of mass, `(x + l sin θ, −l cos θ)` (independent of the
    /// model's `M` and `r`).
    pub(crate) fn energy(p: &CartPoleParams, x: &V4) -> f64 {
        let (th, v, w) = (x[1], x[2], x[3]);
        let vp = (v + p.l * th.cos() * w, p.l * th.sin() * w);
        let kin = 0.5 * p.mc * v * v + 0.5 * p.mp * (vp.0 * vp.0 + vp.1 * vp.1) + 0.5 * p.j * w * w;
        kin - p.mp * p.g * p.l * th.cos()
    }

    /// One RK4 step at the force `u`.
    pub(crate) fn rk4<M: ControlAffine<f64, 4, 1>>(m: &M, x: &V4, u: f64, dt: f64) -> V4 {
        testing::rk4(m, x, &V1::new(u), dt)
    }

    proptest! {
        #[test]
        fn jacobian_matches_finite_differences(
            p in params_strategy(), x in state_strategy(), u in -20.0f64..20.0,
        ) {
            let m = CartPole::<f64>::new(p).unwrap();
            prop_assert_eq!(testing::check_jacobian(&m, &x, &V1::new(u)), Ok(()));
        }

        /// `∂f/∂θ` against central differences of the dynamics through
        /// `with_parameters`.
        #[test]
        fn parameter_sensitivity_matches_finite_differences(
            p in params_strategy(), x in state_strategy(), u in -20.0f64..20.0,
        ) {
            let m = CartPole::<f64>::new(p).unwrap();
            prop_assert_eq!(testing::check_parameter_sensitivity(&m, &x, &V1::new(u)), Ok(()));
        }

        /// Pointwise power balance: `dE/dt = ∇E · f(x, u) = u ẋ`, with `∇E`
        /// by central differences of the Cartesian energy.
        #[test]
        fn energy_rate_is_input_power_pointwise(
            p in params_strategy(), x in state_strategy(), u in -20.0f64..20.0,
        ) {
            let m = CartPole::<f64>::new(p).unwrap();
            let f = m.dynamics(&x, &V1::new(u)).unwrap();
            let h = 1e-6 / (1.0 + f.amax());
            let rate = (energy(&p, &(x + f * h)) - energy(&p, &(x - f * h))) / (2.0 * h);
            let power = u * x[2];
            let scale = 1.0 + power.abs() + (energy(&p, &x).abs() + 1.0) * f.amax();
            prop_assert!((rate - power).abs() <= 1e-6 * scale, "{rate} vs {power}");
        }

        /// The equations of motion as the module docs state them.
        #[test]
        fn equations_of_motion_hold(
            p in params_strategy(), x in state_strategy(), u in -20.0f64..20.0,
        ) {
            let m = CartPole::<f64>::new(p).unwrap();
            let f = m.dynamics(&x, &V1::new(u)).unwrap();
            let (th, w, xdd, thdd) = (x[1], x[3], f[2], f[3]);
            let (mc, mp, l, j, g) = (p.mc, p.mp, p.l, p.j, p.g);
            let e1 = (mc + mp) * xdd + mp * l * th.cos() * thdd - mp * l * th.sin() * w * w - u;
            let e2 = mp * l * th.cos() * xdd + (mp * l * l + j) * thdd + mp * g * l * th.sin();
            let scale = 1.0 + u.abs() + (mc + mp) * xdd.abs() + mp * l * (thdd.abs() + w * w)
                + mp * g * l;
            prop_assert!(e1.abs() <= 1e-10 * scale && e2.abs() <= 1e-10 * scale,
                "{e1} {e2}");
        }
    }

    #[test]
    fn energy_rate_is_input_power_along_a_trajectory() {
        // With u piecewise constant, ∫ u ẋ dt = Σ u Δx exactly, so
        // E(t) − E(0) = Σ u (x at switch out − x at switch in).
        let p = CartPoleParams::nominal();
        let m = CartPole::<f64>::new(p).unwrap();
        let mut x = V4::new(0.0, 0.3, 0.0, 0.0);
        let e0 = energy(&p, &x);
        let mut work = 0.0;
        let dt = 1e-3;
        for (u, steps) in [
            (2.0, 700),
            (-2.0, 1400),
            (2.0, 1400),
            (0.0, 1000),
            (-1.5, 900),
        ] {
            let x_in = x[0];
            for _ in 0..steps {
                x = rk4(&m, &x, u, dt);
            }
            work += u * (x[0] - x_in);
            let de = energy(&p, &x) - e0;
            assert!(
                (de - work).abs() < 1e-9 * (1.0 + e0.abs()),
                "{de} vs {work}"
            );
        }
        assert!(
            work.abs() > 0.1,
            "the test must actually inject energy: {work}"
        );
    }

    #[test]
    fn f32_agrees_with_f64() {
        let p = CartPoleParams::nominal();
        let m64 = CartPole::<f64>::new(p).unwrap();
        let m32 = CartPole::<f32>::new(p).unwrap();
        let x = V4::new(0.3, 2.2, -0.8, 3.0);
        let (f, j) = m64.dynamics_and_jacobian(&x, &V1::new(1.5)).unwrap();
        let (f32_, j32) = m32
            .dynamics_and_jacobian(&x.map(|v| v as f32), &SVector::<f32, 1>::new(1.5))
            .unwrap();
        assert!((f - f32_.map(f64::from)).amax() < 1e-4 * (1.0 + f.amax()));
        assert!((j - j32.map(f64::from)).amax() < 1e-4 * (1.0 + j.amax()));
    }

    #[test]
    fn bad_parameters_refused() {
        let nominal = CartPoleParams::nominal();
        let cases: [(&str, CartPoleParams); 10] = [
            ("mc", CartPoleParams { mc: 0.0, ..nominal }),
            (
                "mp",
                CartPoleParams {
                    mp: -1.0,
                    ..nominal
                },
            ),
            ("l", CartPoleParams { l: 0.0, ..nominal }),
            ("j", CartPoleParams { j: -0.1, ..nominal }),
            (
                "g",
                CartPoleParams {
                    g: -9.81,
                    ..nominal
                },
            ),
            (
                "u_max",
                CartPoleParams {
                    u_max: 0.0,
                    ..nominal
                },
            ),
            (
                "g",
                CartPoleParams {
                    g: f64::NAN,
                    ..nominal
                },
            ),
            (
                "mc",
                CartPoleParams {
                    mc: f64::INFINITY,
                    ..nominal
                },
            ),
            ("j", CartPoleParams { j: 1e7, ..nominal }),
            (
                "u_max",
                CartPoleParams {
                    u_max: f64::NAN,
                    ..nominal
                },
            ),
        ];
        for (name, p) in cases {
            match CartPole::<f64>::new(p) {
                Err(Error::InvalidParameter { name: got, .. }) => assert_eq!(got, name),
                other => panic!("{name}: {other:?}"),
            }
        }
        // A cart 10¹⁰ times lighter than a point-mass pole: det M ≈ 0 at θ = 0.
        let p = CartPoleParams {
            mc: 1e-10,
            mp: 1.0,
            j: 0.0,
            ..nominal
        };
        assert_eq!(CartPole::<f64>::new(p), Err(Error::SingularMassMatrix));
        // j = 0 and g = 0 are fine.
        assert!(CartPole::<f64>::new(CartPoleParams {
            j: 0.0,
            g: 0.0,
            ..nominal
        })
        .is_ok());
        let m = CartPole::<f64>::new(nominal).unwrap();
        assert_eq!(m.params(), nominal);
        assert_eq!(m.input_bounds(), (V1::new(-8.0), V1::new(8.0)));
        let [a, b, c, d] = m.parameters();
        assert_eq!(m.with_parameters(&[a, b, c, d]), Ok(m));
        assert_eq!(m.with_parameters(&[a, 1.5 * b, c, d]).map(|_| ()), Ok(()));
        assert_eq!(
            m.with_parameters(&[a, b, b * b / a, d]),
            Err(Error::SingularMassMatrix)
        );
        assert_eq!(
            m.with_parameters(&[-a, b, c, d]),
            Err(Error::SingularMassMatrix)
        );
        assert!(matches!(
            m.with_parameters(&[a, b, c, f64::NAN]),
            Err(Error::InvalidParameter { name: "mp g l", .. })
        ));
    }

    #[test]
    fn family_table_builds_the_nominal_model() {
        let values: [f64; 6] = core::array::from_fn(|i| CartPole::<f64>::PARAMETERS[i].nominal);
        assert_eq!(CartPole::<f64>::PARAMETERS.len(), 6);
        let names: [&str; 6] = core::array::from_fn(|i| CartPole::<f64>::PARAMETERS[i].name);
        assert_eq!(names, ["mc", "mp", "l", "j", "g", "u_max"]);
        for p in CartPole::<f64>::PARAMETERS {
            assert!(p.lower <= p.nominal && p.nominal <= p.upper, "{}", p.name);
        }
        let m = CartPole::<f64>::build(&values).unwrap();
        assert_eq!(m.params(), CartPoleParams::nominal());
        assert!(CartPole::<f64>::build(&values[..5]).is_err());
        for (name, _) in CartPole::<f64>::PLANT_MISMATCH {
            assert!(names.contains(name));
        }
        assert_eq!(CartPole::<f64>::task(&values), (x0(), xf()));
    }

    #[test]
    fn default_guess_reaches_the_verified_optimum() {
        use crate::pmp::{solve_verified, PmpSettings};
        use crate::solver::{Problem, Settings, Status};
        let values: [f64; 6] = core::array::from_fn(|i| CartPole::<f64>::PARAMETERS[i].nominal);
        let model = CartPole::<f64>::build(&values).unwrap();
        let (x0, xf) = CartPole::<f64>::task(&values);
        let guess = CartPole::<f64>::guess::<32>(&values).unwrap();
        let v = solve_verified::<_, 4, 1, 32>(
            &Problem {
                model: &model,
                x0,
                xf,
            },
            &guess,
            &Settings::default(),
            &PmpSettings::default(),
            &mut |_| {},
        )
        .unwrap();
        let intervals: std::vec::Vec<f64> = v.solution.schedule.signed(0).collect();
        println!(
            "cart-pole optimum: tf {:.6} s, {intervals:?}",
            v.solution.tf
        );
        assert!(v.report.verified, "{:?}", v.report);
        assert_eq!(v.solution.status, Status::Converged);
        assert!(
            v.solution.terminal_error <= 1e-9,
            "{}",
            v.solution.terminal_error
        );
        assert!(intervals.len() >= 5, "{intervals:?}");
        assert!((v.solution.tf - 4.706254).abs() < 1e-5, "{}", v.solution.tf);
    }
}
