//! Plant plus controller, stepped at a fixed rate with RK4.

use nalgebra::{SVector, Vector2, Vector6};

use crate::controller::{ControlOutput, Controller};
use crate::error::{finite, finite_time, positive, Error};
use crate::rk4::rk4_increment_from;
use crate::trig::sin_cos_near;
use crate::vessel::{Vessel, VesselState};
use crate::{c, to_f64, Real};

/// How the controller is sampled inside a step.
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Sampling {
    /// Once at the start of each step, its output held over the step (zero-order hold), as an
    /// embedded autopilot runs it; the integral states by the trapezoid rule.
    #[default]
    Hold,
    /// Inside every RK4 stage, with the integral states part of the integrated state: the
    /// continuous-time closed loop that Theorem 1 is about.
    Continuous,
}

/// The region a run must stay in; leaving it (or any value becoming non-finite) stops the run
/// with [`Error::Diverged`]. The defaults are far outside anything a marine vehicle does and
/// far inside what floats hold, so they only catch runs that have blown up.
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Envelope<T: Real> {
    /// Largest |x|, |y| of the pivot point (m). Default 1e7 (beyond the Earth's size).
    pub max_position_m: T,
    /// Largest |u_r|, |v_r| (m/s). Default 1e3.
    pub max_speed_m_s: T,
    /// Largest |r| (rad/s). Default 1e3.
    pub max_yaw_rate_rad_s: T,
    /// Largest |psi| (rad); psi is not wrapped, so it may wind up. Default 1e6.
    pub max_heading_rad: T,
}

impl<T: Real> Default for Envelope<T> {
    fn default() -> Self {
        Self {
            max_position_m: c(1e7),
            max_speed_m_s: c(1e3),
            max_yaw_rate_rad_s: c(1e3),
            max_heading_rad: c(1e6),
        }
    }
}

impl<T: Real> Envelope<T> {
    /// An envelope with the given bounds (each > 0).
    pub fn new(max_position_m: T, max_speed_m_s: T, max_yaw_rate_rad_s: T, max_heading_rad: T) -> Result<Self, Error> {
        Ok(Self {
            max_position_m: positive("envelope max position (m)", max_position_m)?,
            max_speed_m_s: positive("envelope max speed (m/s)", max_speed_m_s)?,
            max_yaw_rate_rad_s: positive("envelope max yaw rate (rad/s)", max_yaw_rate_rad_s)?,
            max_heading_rad: positive("envelope max heading (rad)", max_heading_rad)?,
        })
    }

    /// The first quantity outside the envelope (NaN counts as outside), if any.
    #[inline]
    pub fn violation(&self, s: &VesselState<T>) -> Option<(&'static str, T)> {
        let checks = [
            ("x (m)", s.position_m.x, self.max_position_m),
            ("y (m)", s.position_m.y, self.max_position_m),
            ("psi (rad)", s.heading_rad, self.max_heading_rad),
            ("u_r (m/s)", s.velocity.x, self.max_speed_m_s),
            ("v_r (m/s)", s.velocity.y, self.max_speed_m_s),
            ("r (rad/s)", s.velocity.z, self.max_yaw_rate_rad_s),
        ];
        checks.into_iter().find(|(_, x, max)| !(x.abs() <= *max)).map(|(what, x, _)| (what, x))
    }
}

/// One recorded instant: the state and the control output computed from it (the output that
/// is applied over the following step in `hold` sampling).
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample<T: Real> {
    /// Steps taken so far.
    pub step: u64,
    /// Time (s), f64 whatever `T` (see [`crate::Line`]).
    pub t_s: f64,
    /// Vessel state.
    pub state: VesselState<T>,
    /// Control output at this state.
    pub output: ControlOutput<T>,
}

/// A plant (a [`Vessel`], which may differ from the controller's model) and a [`Controller`],
/// stepped at a fixed `dt_s` in a constant current.
///
/// Invariant: [`Simulator::sample`] is always consistent, its output computed from its state.
#[derive(Debug, Clone)]
pub struct Simulator<T: Real> {
    plant: Vessel<T>,
    controller: Controller<T>,
    current_m_s: Vector2<T>,
    dt_s: T,
    /// `dt_s` as f64, for the time of each step.
    dt_f64: f64,
    t0_s: f64,
    sampling: Sampling,
    envelope: Envelope<T>,
    sample: Sample<T>,
    /// Whether positions are summed with compensation (f32 and other short floats).
    compensate: bool,
    /// The rounding error of the position sums so far (Kahan), NED (m).
    position_carry: Vector2<T>,
}

/// A hold RK4 step (`k1` given) with every stage's sin/cos from the library: for the rare step
/// whose headings are too far apart for [`sin_cos_near`]; returns the increment. Out of line, so that the common step
/// has no call in its stages (around a call the compiler spills the step's registers).
#[cold]
#[inline(never)]
fn hold_step_library_trig<T: Real>(
    plant: &Vessel<T>,
    f: &Vector2<T>,
    current: &Vector2<T>,
    y: &Vector6<T>,
    k1: &Vector6<T>,
    dt_s: T,
) -> Vector6<T> {
    rk4_increment_from(|_, y: &Vector6<T>| plant.derivative(y, f, current), T::zero(), y, k1, dt_s)
}

impl<T: Real> Simulator<T> {
    /// A simulator from `initial` at time `t0_s`. The controller starts from the integral
    /// states it has (zero for a new one; [`Controller::set_current_estimate_m_s`] for a
    /// bumpless start); its [`Controller::max_gap_s`] is raised to at least 1.5 `dt_s`, so
    /// that no step of the simulator counts as a gap.
    ///
    /// Positions are summed with Kahan's compensation when `T` is shorter than f64 (f32): the
    /// plant's position grows by some 0.01 m a step, and at 600 m f32 rounds each increment by
    /// up to 3e-5 m, a drift of 3e-3 m/s that the integral states would take for current.
    pub fn new(
        plant: Vessel<T>,
        mut controller: Controller<T>,
        current_m_s: Vector2<T>,
        initial: VesselState<T>,
        dt_s: T,
        sampling: Sampling,
        t0_s: f64,
    ) -> Result<Self, Error> {
        finite("current x (m/s)", current_m_s.x)?;
        finite("current y (m/s)", current_m_s.y)?;
        positive("dt (s)", dt_s)?;
        finite_time("t0 (s)", t0_s)?;
        let dt_f64 = to_f64(dt_s);
        if !(t0_s + dt_f64 > t0_s) {
            return Err(Error::InvalidParameter {
                name: "t0 (s)",
                value: t0_s,
                expected: "small enough that t0 + dt > t0 (else time cannot advance)",
            });
        }
        initial.check_finite("initial state")?;
        let envelope = Envelope::default();
        if let Some((what, value)) = envelope.violation(&initial) {
            return Err(Error::InvalidParameter {
                name: what,
                value: to_f64(value),
                expected: "inside the envelope in the initial state (|position| <= 1e7 m, |speed| <= 1e3 m/s, |r| <= 1e3 rad/s, |psi| <= 1e6 rad)",
            });
        }
        if controller.max_gap_s() < 1.5 * dt_f64 {
            controller.set_max_gap_s(1.5 * dt_f64)?;
        }
        // The first update integrates nothing: the controller starts from its integral states.
        let integral = controller.integral_m_s();
        controller.set_integral_m_s(integral)?;
        let output = controller.update(t0_s, &initial)?;
        let sample = Sample { step: 0, t_s: t0_s, state: initial, output };
        let compensate = c::<T>(1.0 + 1e-10) == T::one();
        Ok(Self {
            plant,
            controller,
            current_m_s,
            dt_s,
            dt_f64,
            t0_s,
            sampling,
            envelope,
            sample,
            compensate,
            position_carry: Vector2::zeros(),
        })
    }

    /// A simulator in a saved state, for restoring one (pickling) so that it continues bit
    /// for bit as the saved one would: the arguments are what [`Simulator::plant`],
    /// [`Simulator::controller`], [`Simulator::current_m_s`], [`Simulator::dt_s`],
    /// [`Simulator::sampling`], [`Simulator::t0_s`], [`Simulator::envelope`],
    /// [`Simulator::sample`] (its step, time, state and output) and
    /// [`Simulator::position_carry`] returned. Unlike
    /// [`Simulator::new`] it neither updates the controller nor changes its largest gap: the
    /// sample's output is the one the next step applies (in hold sampling) as it is.
    ///
    /// Validated as by [`Simulator::new`], and the sample must be consistent: its time exactly
    /// `t0_s + dt_s * step` (as [`Simulator::step`] computes it), its state finite and inside
    /// the envelope, its inputs `tau` and `f` finite, and the carry finite.
    #[allow(clippy::too_many_arguments)]
    pub fn from_parts(
        plant: Vessel<T>,
        controller: Controller<T>,
        current_m_s: Vector2<T>,
        dt_s: T,
        sampling: Sampling,
        t0_s: f64,
        envelope: Envelope<T>,
        (step, t_s, state, output): (u64, f64, VesselState<T>, ControlOutput<T>),
        position_carry: Vector2<T>,
    ) -> Result<Self, Error> {
        let sample = Sample { step, t_s, state, output };
        finite("current x (m/s)", current_m_s.x)?;
        finite("current y (m/s)", current_m_s.y)?;
        positive("dt (s)", dt_s)?;
        finite_time("t0 (s)", t0_s)?;
        Envelope::new(envelope.max_position_m, envelope.max_speed_m_s, envelope.max_yaw_rate_rad_s, envelope.max_heading_rad)?;
        let dt_f64 = to_f64(dt_s);
        if !(t0_s + dt_f64 > t0_s) {
            return Err(Error::InvalidParameter {
                name: "t0 (s)",
                value: t0_s,
                expected: "small enough that t0 + dt > t0 (else time cannot advance)",
            });
        }
        if sample.t_s != t0_s + dt_f64 * (sample.step as f64) {
            return Err(Error::InvalidParameter {
                name: "sample time t (s)",
                value: sample.t_s,
                expected: "t0 + dt * step, as the simulator computes it",
            });
        }
        sample.state.check_finite("sample state")?;
        if let Some((what, value)) = envelope.violation(&sample.state) {
            return Err(Error::InvalidParameter { name: what, value: to_f64(value), expected: "inside the envelope in the sample" });
        }
        let out = &sample.output;
        for (what, x) in [
            ("sample output tau_u", out.tau.x),
            ("sample output tau_r", out.tau.y),
            ("sample output thrust", out.f.x),
            ("sample output rudder", out.f.y),
            ("sample integral x (m s)", out.integral_m_s.x),
            ("sample integral y (m s)", out.integral_m_s.y),
            ("position carry x (m)", position_carry.x),
            ("position carry y (m)", position_carry.y),
        ] {
            finite(what, x)?;
        }
        let compensate = c::<T>(1.0 + 1e-10) == T::one();
        Ok(Self {
            plant,
            controller,
            current_m_s,
            dt_s,
            dt_f64,
            t0_s,
            sampling,
            envelope,
            sample,
            compensate,
            position_carry,
        })
    }

    /// `y + increment` for the six plant states, the position with compensated summation when
    /// [`Simulator::new`] chose it; returns the new carry too.
    #[inline(always)]
    fn advance(&self, y: &Vector6<T>, increment: &Vector6<T>) -> (Vector6<T>, Vector2<T>) {
        let mut y_next = y + increment;
        let mut carry = self.position_carry;
        if self.compensate {
            for i in 0..2 {
                let d = increment[i] - carry[i];
                let sum = y[i] + d;
                carry[i] = (sum - y[i]) - d;
                y_next[i] = sum;
            }
        }
        (y_next, carry)
    }

    /// The present sample.
    pub fn sample(&self) -> &Sample<T> {
        &self.sample
    }

    /// The step (s).
    pub fn dt_s(&self) -> T {
        self.dt_s
    }

    /// The sampling mode.
    pub fn sampling(&self) -> Sampling {
        self.sampling
    }

    /// The controller (with its present integral states).
    pub fn controller(&self) -> &Controller<T> {
        &self.controller
    }

    /// The plant.
    pub fn plant(&self) -> &Vessel<T> {
        &self.plant
    }

    /// The true current (NED, m/s).
    pub fn current_m_s(&self) -> Vector2<T> {
        self.current_m_s
    }

    /// The time of step 0 (s).
    pub fn t0_s(&self) -> f64 {
        self.t0_s
    }

    /// The envelope (see [`Envelope`]).
    pub fn envelope(&self) -> &Envelope<T> {
        &self.envelope
    }

    /// The rounding error of the compensated position sums so far (NED, m): always zero in
    /// f64, which sums without compensation (see [`Simulator::new`]).
    pub fn position_carry(&self) -> Vector2<T> {
        self.position_carry
    }

    /// Replaces the envelope (see [`Envelope`]).
    pub fn set_envelope(&mut self, envelope: Envelope<T>) {
        self.envelope = envelope;
    }

    /// How many steps make `duration_s`, rounded to the nearest whole step; fails unless the
    /// duration is finite, positive and at least one step long.
    pub fn steps_for(&self, duration_s: T) -> Result<u64, Error> {
        positive("duration (s)", duration_s)?;
        let steps = to_f64((duration_s / self.dt_s).round());
        // "At least one step": a duration a rounding error short of dt still counts as one.
        if steps < 1.0 || duration_s < self.dt_s * c(1.0 - 1e-9) {
            return Err(Error::InvalidParameter {
                name: "duration (s)",
                value: to_f64(duration_s),
                expected: "at least one step dt long",
            });
        }
        if !(steps < 9.0e15) {
            return Err(Error::InvalidParameter {
                name: "duration (s)",
                value: to_f64(duration_s),
                expected: "fewer than 9e15 steps",
            });
        }
        Ok(steps as u64)
    }

    /// Advances one step. On [`Error::Diverged`] the simulator keeps its last good sample.
    pub fn step(&mut self) -> Result<&Sample<T>, Error> {
        let now = &self.sample;
        let step = now.step + 1;
        // Time from the step count, so that it does not accumulate rounding over long runs.
        let t_next = self.t0_s + self.dt_f64 * (step as f64);
        let y = now.state.to_vector();
        let diverged = |what: &'static str, value: T| Error::Diverged {
            step,
            t_s: to_f64(t_next),
            what,
            value: to_f64(value),
        };
        let (state, output, carry) = match self.sampling {
            Sampling::Hold => {
                let f = now.output.f;
                let (plant, current) = (&self.plant, &self.current_m_s);
                // One library sin/cos per step, of the first heading; the later headings of the
                // step (stages and end) are a small turn away, and get theirs by angle addition
                // from it (`trig::sin_cos_near`). Fresh every step, so the series' rounding never
                // accumulates; and nothing waits for the call, as the stages' velocities do not
                // depend on the heading. A step that turned too far for the series (1/16 rad: a
                // yaw rate over 6 rad/s at dt = 0.01 s, over 0.6 rad/s at dt = 0.1 s) is taken
                // again with the library's throughout, which costs about both steps' time.
                let trig0 = y[2].sin_cos();
                let psi0 = y[2];
                let mut near = true;
                let k1 = plant.derivative_trig(&y, trig0, &f, current);
                let stage = |_, y: &Vector6<T>| {
                    let (trig, ok) = sin_cos_near(y[2], psi0, trig0);
                    near &= ok;
                    plant.derivative_trig(y, trig, &f, current)
                };
                let mut increment = rk4_increment_from(stage, T::zero(), &y, &k1, self.dt_s);
                // The controller's sin/cos of the new heading the same way: the library's would
                // keep it waiting, and the next step starts from the controller's output.
                let (mut trig, ok) = sin_cos_near(y[2] + increment[2], psi0, trig0);
                if !(near && ok) {
                    increment = hold_step_library_trig(plant, &f, current, &y, &k1, self.dt_s);
                    trig = (y[2] + increment[2]).sin_cos();
                }
                let (y_next, carry) = self.advance(&y, &increment);
                let state = VesselState::from_vector(&y_next);
                if let Some((what, value)) = self.envelope.violation(&state) {
                    return Err(diverged(what, value));
                }
                // The state is finite and time moves forward, so only a non-finite output
                // can fail here; report it as the divergence it is.
                let output = self.controller.update_trig(t_next, &state, trig).map_err(|e| match e {
                    Error::Overflow { what, value } => Error::Diverged { step, t_s: t_next, what, value },
                    other => other,
                })?;
                (state, output, carry)
            }
            Sampling::Continuous => {
                let mut y8 = SVector::<T, 8>::zeros();
                y8.fixed_rows_mut::<6>(0).copy_from(&y);
                y8.fixed_rows_mut::<2>(6).copy_from(&now.output.integral_m_s);
                let (plant, controller, current) = (&self.plant, &self.controller, &self.current_m_s);
                // Stage times as offsets from the step's start, added to the time since the
                // line's origin in T (the f64 clock is never rounded to T).
                let elapsed_now = controller.line().elapsed(now.t_s);
                let mut closed_loop = |t, y8: &SVector<T, 8>| {
                    let y6: Vector6<T> = y8.fixed_rows::<6>(0).into_owned();
                    let integral = Vector2::new(y8[6], y8[7]);
                    // One sin/cos per stage, shared by the controller and the plant.
                    let trig = y6[2].sin_cos();
                    let out = controller.evaluate_elapsed(elapsed_now + t, &VesselState::from_vector(&y6), &integral, trig);
                    let d6 = plant.derivative_trig(&y6, trig, &out.f, current);
                    let mut d8 = SVector::<T, 8>::zeros();
                    d8.fixed_rows_mut::<6>(0).copy_from(&d6);
                    d8.fixed_rows_mut::<2>(6).copy_from(&out.integral_rate_m);
                    d8
                };
                let k1 = closed_loop(T::zero(), &y8);
                let increment8 = rk4_increment_from(&mut closed_loop, T::zero(), &y8, &k1, self.dt_s);
                let y8_next = y8 + increment8;
                let (y_next, carry) = self.advance(&y, &increment8.fixed_rows::<6>(0).into_owned());
                let state = VesselState::from_vector(&y_next);
                let integral = Vector2::new(y8_next[6], y8_next[7]);
                if let Some((what, value)) = self.envelope.violation(&state) {
                    return Err(diverged(what, value));
                }
                for (what, x) in [("integral x (m s)", integral.x), ("integral y (m s)", integral.y)] {
                    if !x.is_finite() {
                        return Err(diverged(what, x));
                    }
                }
                let trig = state.heading_rad.sin_cos();
                let elapsed = self.controller.line().elapsed(t_next);
                let output = self.controller.evaluate_elapsed(elapsed, &state, &integral, trig);
                for (what, x) in [
                    ("controller output tau_u", output.tau.x),
                    ("controller output tau_r", output.tau.y),
                    ("controller output thrust", output.f.x),
                    ("controller output rudder", output.f.y),
                ] {
                    if !x.is_finite() {
                        return Err(diverged(what, x));
                    }
                }
                self.controller.set_integral(t_next, &output);
                (state, output, carry)
            }
        };
        // Only now, with the step accepted: a failed step leaves the sample as it was.
        self.sample = Sample { step, t_s: t_next, state, output };
        self.position_carry = carry;
        Ok(&self.sample)
    }

    /// Takes `steps` steps, handing each new sample to `on_sample`; stops at the first error.
    pub fn run(&mut self, steps: u64, mut on_sample: impl FnMut(&Sample<T>)) -> Result<(), Error> {
        for _ in 0..steps {
            on_sample(self.step()?);
        }
        Ok(())
    }
}
