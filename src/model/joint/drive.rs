//! A revolute's drive: the angle prescribed by a law `theta_d(t)`
//! ([`DriveLaw`]), as the joint's last equation
//!
//! ```text
//! g(z, t) = cos theta_d (u . q) - sin theta_d (u . p) = |u| sin(theta - theta_d)
//! ```
//!
//! with `u` fixed in side a, `p` fixed in side b (equal to `u` at t = 0),
//! `q = n x p` and `n` the axis: bilinear in `z`, its coefficients
//! depending on time.

use super::{Equation, Joint};

/// A drive's law: the revolute angle `theta_d(t)` \[rad\] (MULTIBODY.md).
#[derive(Clone, Debug, PartialEq)]
pub enum DriveLaw {
    /// `w t`.
    ConstantRate {
        /// `w` [rad/s]
        rate: f64,
    },
    /// Simo & Vu-Quoc (1986): `(w/T)(t^2/2 + (T/2pi)^2 (cos(2 pi t/T) - 1))`
    /// for `t <= T`, `w (t - T/2)` after.
    SpinUp {
        /// `w` [rad/s]
        rate: f64,
        /// `T` \[s\]
        ramp: f64,
    },
    /// `A sin(2 pi f t)`.
    Harmonic {
        /// `A` \[rad\]
        amplitude: f64,
        /// `f` \[Hz\]
        frequency: f64,
    },
    /// Linear between the rows `(t, angle)`, the last value held.
    Table(crate::model::table::TimeTable),
}

impl DriveLaw {
    /// The largest `|theta'|` over `[0, t_end]` [rad/s]: `w` for a
    /// constant rate, the rate at `min(t_end, T)` for a spin-up (it grows
    /// monotonically over the ramp), `A 2 pi f` for a harmonic law (its rate
    /// at t = 0), the steepest segment of a table.
    pub fn max_rate(&self, t_end: f64) -> f64 {
        match self {
            Self::ConstantRate { rate } => rate.abs(),
            Self::SpinUp { ramp, .. } => self.at(t_end.min(*ramp)).1.abs(),
            Self::Harmonic { amplitude, frequency } => (amplitude * std::f64::consts::TAU * frequency).abs(),
            Self::Table(table) => table.max_slope(0, t_end),
        }
    }

    /// `(theta, theta', theta'')` at `t`.
    pub fn at(&self, t: f64) -> (f64, f64, f64) {
        use std::f64::consts::TAU;
        match self {
            Self::ConstantRate { rate } => (rate * t, *rate, 0.0),
            Self::SpinUp { rate, ramp } => {
                let (w, big_t) = (*rate, *ramp);
                if t <= big_t {
                    let k = TAU / big_t;
                    (
                        w / big_t * (0.5 * t * t + ((k * t).cos() - 1.0) / (k * k)),
                        w / big_t * (t - (k * t).sin() / k),
                        w / big_t * (1.0 - (k * t).cos()),
                    )
                } else {
                    (w * (t - 0.5 * big_t), w, 0.0)
                }
            }
            Self::Harmonic { amplitude, frequency } => {
                let k = TAU * frequency;
                (amplitude * (k * t).sin(), amplitude * k * (k * t).cos(), -amplitude * k * k * (k * t).sin())
            }
            Self::Table(table) => {
                let (angle, slope) = table.at(t, 0);
                (angle, slope, 0.0)
            }
        }
    }
}

impl Joint {
    /// The drive's equation at `t`, `cos theta_d (u . q) - sin theta_d (u . p)`.
    pub fn drive_equation(&self, t: f64) -> Option<Equation> {
        let (uq, up) = self.drive.as_ref()?;
        let (theta, _, _) = self.spec.drive.as_ref()?.at(t);
        Some(Equation::combine(theta.cos(), uq, -theta.sin(), up))
    }

    /// The drive equation's explicit time derivatives at `(z, z', t)`:
    /// `g_t = -theta_d' (s (u.q) + c (u.p))` and the part of `g''` that is
    /// not `G z'' + z'^T H z'`:
    /// `2 theta_d' (-s grad(u.q) - c grad(u.p)) . z' + theta_d'' (-s (u.q) - c (u.p)) - theta_d'^2 g`.
    pub fn drive_rates(&self, z: &[f64], zdot: &[f64], t: f64) -> Option<(f64, f64)> {
        let (uq, up) = self.drive.as_ref()?;
        let (theta, rate, accel) = self.spec.drive.as_ref()?.at(t);
        let (s, c) = theta.sin_cos();
        let (eq, ep) = (uq.value(z), up.value(z));
        let slope = |e: &Equation| {
            let mut g = Vec::new();
            e.gradient(z, &mut g);
            g.iter().map(|&(i, v)| v * zdot[i]).sum::<f64>()
        };
        let g = c * eq - s * ep;
        let g_t = -rate * (s * eq + c * ep);
        let extra = 2.0 * rate * (-s * slope(uq) - c * slope(up)) + accel * (-s * eq - c * ep) - rate * rate * g;
        Some((g_t, extra))
    }

    /// `g_t` of the drive equation at `(z, t)` were the drive's rate `rate`
    /// [rad/s] in place of its law's: `-rate (s (u.q) + c (u.p))`, with
    /// `theta_d(t)`'s sine and cosine.
    pub fn drive_rate_term(&self, z: &[f64], t: f64, rate: f64) -> Option<f64> {
        let (uq, up) = self.drive.as_ref()?;
        let (s, c) = self.spec.drive.as_ref()?.at(t).0.sin_cos();
        Some(-rate * (s * uq.value(z) + c * up.value(z)))
    }

    /// The torque about the axis that the drive exerts on side a [N m], for
    /// its multiplier `lambda` at `(z, t)`: the constraint force `-G^T lambda`
    /// does the virtual work `-lambda |u| cos(theta - theta_d) d theta`.
    pub fn drive_torque(&self, z: &[f64], lambda: f64, t: f64) -> Option<f64> {
        let (uq, up) = self.drive.as_ref()?;
        let (theta, _, _) = self.spec.drive.as_ref()?.at(t);
        let (s, c) = theta.sin_cos();
        // d g / d theta = |u| cos(theta - theta_d) = c (u.p) + s (u.q).
        Some(-lambda * (c * up.value(z) + s * uq.value(z)))
    }
}
