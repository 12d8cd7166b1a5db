//! The closed loop as it runs, sampled at a fixed step, linearised at its equilibrium: the
//! condition that a step `dt` keeps the steady state of Theorem 1 / Corollary 1 (or of ILOS)
//! stable, for any vessel, hand distance, gains, controller and sampling kind.
//!
//! # Why the whole loop
//!
//! The outer-loop conditions `sampled_x` / `sampled_y` ([`crate::check_conditions_sampled`])
//! model each axis of `h` as a double integrator driven by `mu` held over the step. The real
//! loop holds the *forces* `f` over the step, while the vessel's own dynamics (sway and yaw,
//! the `1/l` of eq. 9) move within it: with `l = 0.3 m` the LAUV diverges at `dt = 0.1 s`
//! although the double-integrator model is stable up to 0.2 s, and neither `l` nor the vessel
//! appears in that model. Here the step is the simulator's own ([`Simulator::step`]): the
//! plant (linear or with its extra terms) integrated by RK4 with `f` held (hold sampling) or
//! the controller inside every stage (continuous sampling), the integral states by the
//! trapezoid rule, exactly as a run takes it.
//!
//! # The map and its coordinates
//!
//! The state at a sampling instant is `z = (p_along, p_cross, psi, u_r, v_r, r, s_x, s_y)`:
//! the pivot point in the line frame relative to the reference point `p_d(t_k)`, the heading
//! (NED), the water-relative velocities and the integral states as the controller reports
//! them ([`Autopilot::integral`]). In hold sampling this is the whole state: the held input
//! `f_k` is the law at `(z_k)` and the trapezoid's previous rate is the error at `z_k`. On a
//! straight line at constant speed in a constant current, the step `z_k -> z_{k+1}` is the same
//! map `F` at every `k` (the reference moves by `u_d dt` along the line, and nothing depends on
//! the time otherwise). In path following (and ILOS) nothing depends on the position along the
//! line, and the along-line integral state is identically 0: those coordinates are *free*,
//! their rows and columns of the Jacobian are set to 0, which leaves the other eigenvalues as
//! they are and adds eigenvalues 0.
//!
//! # Equilibrium and linearisation
//!
//! The equilibrium `F(z*) = z*` is found by Newton's method from the steady state the theorem
//! predicts (`h` on the reference, the crab angle, `u_r = U_d`, the integral states of the
//! current, [`Autopilot::check`]); with a plant that is not the model (quadratic drag, fin
//! lift) it lies elsewhere, and Newton finds it there. The Jacobian `J = dF/dz` is taken by
//! central differences (steps `eps^(1/3) max(|z_i|, 1)`). The condition is the spectral radius
//! of `J` at `z*`: below 1, the sampled loop is locally exponentially stable at its
//! equilibrium (Lyapunov's indirect method for maps); above 1, it is not.
//!
//! What it covers: the neighbourhood of the steady state, in the constant current given, with
//! the inputs inside their limits (the limits and the navigation noise are not part of `F`).
//! What it does not: the transient from a start far away, saturated inputs, rate limits,
//! noise; a pre-flight run of the scenario covers those ([`preflight`]). Nor the actuators'
//! lags ([`crate::ActuatorDynamics`]): the map is that of instant actuators, its state has no
//! actuator output, so the phase lag a slow servo adds to the loop is not in the radius (the
//! rate limits do not bind near a steady state, but a lag acts there). A pre-flight run flies
//! the world's actuators, lags included, and is the check for them.

use nalgebra::{linalg::Schur, SMatrix, SVector, Vector2, Vector3};

use crate::actuators::{Actuators, Saturation, Side};
use crate::autopilot::Autopilot;
use crate::conditions::{check_conditions_sampled, Condition, ConditionReport, Relation, SAMPLED_STEP_MARGIN};
use crate::controller::Mode;
use crate::error::{finite, positive, Error};
use crate::plant::Plant;
use crate::simulator::{Envelope, Sampling, Simulator, World};
use crate::vessel::VesselState;
use crate::real::{c, Real};

/// Dimension of the loop's state `z` (see the module documentation).
pub const LOOP_STATES: usize = 8;

type Z<T> = SVector<T, LOOP_STATES>;
type J<T> = SMatrix<T, LOOP_STATES, LOOP_STATES>;

/// Indices of `z` that are free (see the module documentation): position along the line and
/// the along-line integral.
const ALONG: usize = 0;
const INTEGRAL_ALONG: usize = 6;

/// Most Newton iterations for the equilibrium.
const NEWTON_ITERATIONS: usize = 40;

/// The sampled loop at its equilibrium, as [`sampled_loop`] finds it.
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampledLoop<T: Real> {
    /// The spectral radius of the one-step map's Jacobian at the equilibrium (NaN if the
    /// eigenvalues could not be computed).
    pub spectral_radius: T,
    /// Whether Newton's method found the equilibrium (`|F(z) - z|` within its tolerance). When
    /// false, `spectral_radius` is that of the last iterate and says little.
    pub equilibrium_found: bool,
    /// The pivot point at a sampling instant relative to the reference point, line frame
    /// `[along, across]` (m); `along` is 0 where it is free (path following, ILOS).
    pub pivot_from_reference_m: Vector2<T>,
    /// Heading (NED, rad) and `[u_r, v_r, r]` at the equilibrium.
    pub heading_rad: T,
    /// `[u_r (m/s), v_r (m/s), r (rad/s)]` at the equilibrium.
    pub velocity: Vector3<T>,
    /// The integral states at the equilibrium, as [`Autopilot::integral`] reports them.
    pub integral: Vector2<T>,
    /// `max |F(z) - z|` at the equilibrium returned.
    pub residual: T,
    /// `dF/dz` at the equilibrium, `z` as in the module documentation (free rows and columns
    /// 0): a deviation `d` from it is `jacobian^n d` after `n` steps, to first order. NaN where
    /// the map could not be stepped.
    pub jacobian: SMatrix<T, LOOP_STATES, LOOP_STATES>,
}

/// The one-step map of the module documentation, for one plant, controller, current, step.
struct OneStep<'a, T: Real> {
    plant: &'a Plant<T>,
    base: Autopilot<T>,
    current_m_s: Vector2<T>,
    dt_s: T,
    sampling: Sampling,
    free: [bool; LOOP_STATES],
    /// How far the reference point moves along the line in one step (m): `u_d dt` in tracking.
    reference_advance_m: T,
}

impl<T: Real> OneStep<'_, T> {
    fn apply(&self, z: &Z<T>) -> Result<Z<T>, Error> {
        let mut autopilot = self.base.clone();
        autopilot.set_integral_states(Vector2::new(z[6], z[7]))?;
        let line = *autopilot.line();
        let state = VesselState {
            position_m: line.start_m() + line.vector_to_ned(&Vector2::new(z[0], z[1])),
            heading_rad: z[2],
            velocity: Vector3::new(z[3], z[4], z[5]),
        };
        let world = World::paper(self.current_m_s)?;
        let mut sim = Simulator::in_world(self.plant.clone(), autopilot, world, None, state, self.dt_s, self.sampling, 0.0)?;
        // Far from anything a vessel does, but the map must not stop on the default envelope.
        sim.set_envelope(Envelope::new(c(1e12), c(1e9), c(1e9), c(1e12))?);
        let next = *sim.step()?;
        let p = line.to_line_frame(&next.state.position_m);
        let integral = sim.autopilot().integral();
        let mut out = Z::from([
            p.x - self.reference_advance_m,
            p.y,
            next.state.heading_rad,
            next.state.velocity.x,
            next.state.velocity.y,
            next.state.velocity.z,
            integral.x,
            integral.y,
        ]);
        for (i, free) in self.free.iter().enumerate() {
            if *free {
                out[i] = T::zero();
            }
        }
        Ok(out)
    }

    /// `dF/dz` at `z` by central differences; free columns (and rows, by `apply`) are 0.
    fn jacobian(&self, z: &Z<T>) -> Result<J<T>, Error> {
        let step: T = T::default_epsilon().cbrt();
        let mut j = J::<T>::zeros();
        for i in 0..LOOP_STATES {
            if self.free[i] {
                continue;
            }
            let h = step * z[i].abs().max(T::one());
            let (mut plus, mut minus) = (*z, *z);
            plus[i] += h;
            minus[i] -= h;
            let column = (self.apply(&plus)? - self.apply(&minus)?) / (plus[i] - minus[i]);
            j.set_column(i, &column);
        }
        Ok(j)
    }
}

/// The sampled closed loop of `autopilot` on its line, flying `plant` in the constant current
/// `current_m_s` (NED, m/s) at the step `dt_s` with `sampling`: its equilibrium and the
/// spectral radius of its one-step map there (see the module documentation).
///
/// Fails for a non-finite current or a step that is not positive and finite; an equilibrium
/// that Newton's method does not find (or a map that fails on the way: no equilibrium) is
/// reported ([`SampledLoop::equilibrium_found`] false, the radius NaN if no Jacobian could be
/// taken), not an error.
pub fn sampled_loop<T: Real>(
    plant: &Plant<T>,
    autopilot: &Autopilot<T>,
    current_m_s: Vector2<T>,
    dt_s: T,
    sampling: Sampling,
) -> Result<SampledLoop<T>, Error> {
    finite("current x (m/s)", current_m_s.x)?;
    finite("current y (m/s)", current_m_s.y)?;
    positive("dt (s)", dt_s)?;
    // A fresh controller on the same line, its clock starting at 0 at the line's start.
    let mut base = autopilot.clone();
    base.reset();
    // Inside the limits: no input saturated (a simulator's controller keeps the last step's).
    base.set_saturation(Saturation::NONE);
    let line = autopilot.line().with_time_origin(0.0)?;
    base.set_line(line, 0.0)?;
    let report = base.check(current_m_s)?;
    let mode = base.mode();
    let path_following = mode == Mode::PathFollowing;
    let mut free = [false; LOOP_STATES];
    free[ALONG] = path_following;
    free[INTEGRAL_ALONG] = path_following;
    let map = OneStep {
        plant,
        current_m_s,
        dt_s,
        sampling,
        free,
        reference_advance_m: if path_following { T::zero() } else { line.speed_m_s() * dt_s },
        base: base.clone(),
    };

    // The predicted steady state: h on the reference (pivot l behind it along the heading),
    // the crab angle, u_r = U_d, the integral states of the current.
    let steady = &report.steady_state;
    let crab = steady.crab_angle_rad;
    let l = base.hand_distance_m();
    let mut estimate = base.clone();
    estimate.set_current_estimate_m_s(current_m_s)?;
    let integral = estimate.integral();
    let mut z = Z::from([
        -l * crab.cos(),
        -l * crab.sin(),
        steady.heading_rad,
        steady.relative_speed_m_s,
        T::zero(),
        T::zero(),
        integral.x,
        integral.y,
    ]);
    for (i, is_free) in free.iter().enumerate() {
        if *is_free {
            z[i] = T::zero();
        }
    }

    // Newton's method. A step of the map that fails (the iterate has wandered where the loop
    // blows up within one step, or out of the simulator's domain: a current no heading can
    // hold, a loop with no equilibrium) ends the search: no equilibrium found, not an error.
    let tolerance = T::default_epsilon().powf(c(0.75));
    let identity = J::<T>::identity();
    let nan = T::zero() / T::zero();
    let mut residual = nan;
    let mut found = false;
    let mut j = map.jacobian(&z).ok();
    for _ in 0..NEWTON_ITERATIONS {
        let (Some(jz), Ok(fz)) = (j, map.apply(&z)) else {
            break;
        };
        let g = fz - z;
        residual = g.amax();
        if residual <= tolerance * (T::one() + z.amax()) {
            found = true;
            break;
        }
        let Some(delta) = (jz - identity).lu().solve(&(-g)) else {
            break;
        };
        if !delta.iter().all(|x| x.is_finite()) {
            break;
        }
        z += delta;
        j = map.jacobian(&z).ok();
    }
    let spectral_radius = j.map_or(nan, |j| spectral_radius(&j));
    Ok(SampledLoop {
        spectral_radius,
        equilibrium_found: found,
        pivot_from_reference_m: Vector2::new(z[0], z[1]),
        heading_rad: z[2],
        velocity: Vector3::new(z[3], z[4], z[5]),
        integral: Vector2::new(z[6], z[7]),
        residual,
        jacobian: j.unwrap_or_else(|| J::<T>::from_element(nan)),
    })
}

/// The largest `|lambda|` of `j` (NaN if the Schur decomposition does not converge or `j` is
/// not finite).
fn spectral_radius<T: Real>(j: &J<T>) -> T {
    let nan = T::zero() / T::zero();
    if !j.iter().all(|x| x.is_finite()) {
        return nan;
    }
    match Schur::try_new(*j, T::default_epsilon(), 100_000) {
        Some(schur) => schur.complex_eigenvalues().iter().fold(T::zero(), |m, z| m.max((z.re * z.re + z.im * z.im).sqrt())),
        None => nan,
    }
}

/// The largest step (s) at which the sampled loop ([`sampled_loop`]) is stable with the step
/// margin `margin` (stable at `(1 + margin) dt`), by doubling from `dt_min_s` until it is not
/// and bisecting to a relative width of `1e-3`. `None` if it is unstable at `dt_min_s` already,
/// or stable up to `2^20 dt_min_s`.
///
/// This assumes the stable steps form one interval `(0, dt_max)`, as they do for a stable
/// continuous loop whose fast poles leave the unit circle as `dt` grows; the tests scan it.
pub fn largest_stable_loop_dt_s<T: Real>(
    plant: &Plant<T>,
    autopilot: &Autopilot<T>,
    current_m_s: Vector2<T>,
    sampling: Sampling,
    dt_min_s: T,
    margin: T,
) -> Result<Option<T>, Error> {
    let stable = |dt: T| -> Result<bool, Error> {
        let l = sampled_loop(plant, autopilot, current_m_s, dt * (T::one() + margin), sampling)?;
        Ok(l.equilibrium_found && l.spectral_radius < T::one())
    };
    let mut lo = positive("smallest dt (s)", dt_min_s)?;
    if !stable(lo)? {
        return Ok(None);
    }
    let two: T = c(2.0);
    let mut hi = lo * two;
    let mut found = false;
    for _ in 0..20 {
        if !stable(hi)? {
            found = true;
            break;
        }
        lo = hi;
        hi *= two;
    }
    if !found {
        return Ok(None);
    }
    let tolerance: T = c(1e-3);
    while hi - lo > tolerance * hi {
        let mid = (lo + hi) * c(0.5);
        if stable(mid)? {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok(Some(lo))
}

/// What a pre-flight run ([`preflight`]) saw.
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Preflight {
    /// Steps flown (fewer than asked if the run left the envelope or failed).
    pub steps_flown: u64,
    /// The steps asked for.
    pub steps_planned: u64,
    /// Where the run left the envelope or failed: step, time (s), what and its value.
    pub diverged: Option<(u64, f64, &'static str, f64)>,
    /// How often an applied input went from one limit to the other within
    /// [`CHATTER_STEPS`] steps in the second half of the run, the larger count of thrust and
    /// rudder.
    pub limit_switches: u32,
    /// Which input `limit_switches` counts: `"thrust"` or `"rudder"` (`""` if none switched).
    pub switching_input: &'static str,
}

/// An input that reaches the opposite limit within this many steps of leaving one is
/// switching between its limits (a limit cycle of a period of at most twice this).
pub const CHATTER_STEPS: u64 = 5;

/// More switches than this in the second half of a pre-flight run is an input oscillating
/// between its limits. A turn at the start may swing the rudder from one limit to the other
/// many times and still converge (the test USV of `tests/sampled_loop.rs` with its limits and
/// `l = 0.3 m` does so for most of a minute); a limit cycle goes on switching every few steps
/// for as long as it lasts, so only the second half is counted.
pub const MAX_LIMIT_SWITCHES: u32 = 10;

impl Preflight {
    /// Whether the pre-flight run stayed inside the simulator's envelope for every step
    /// planned.
    pub fn stayed_inside(&self) -> bool {
        self.diverged.is_none() && self.steps_flown == self.steps_planned
    }

    /// Whether no input oscillated between its limits.
    pub fn inputs_settled(&self) -> bool {
        self.limit_switches <= MAX_LIMIT_SWITCHES
    }
}

/// Counts limit-to-limit switches of one input.
#[derive(Debug, Clone, Copy, Default)]
struct SwitchCounter {
    /// The last limit the input was at, and the last step it was there.
    last: Option<(Side, u64)>,
    switches: u32,
}

impl SwitchCounter {
    fn observe(&mut self, side: Side, step: u64) {
        if side == Side::Free {
            return;
        }
        if let Some((last_side, last_step)) = self.last
            && last_side != side
            && step - last_step <= CHATTER_STEPS
        {
            self.switches += 1;
        }
        self.last = Some((side, step));
    }
}

/// Flies `sim` for `steps` steps inside its envelope (the run's own: a start the run survives
/// passes, as the paper's ideal actuators may yaw a vessel at tens of rad/s for a few steps and
/// still converge), counting the switches of each applied input between its limits in the
/// second half: the transient that the local condition of [`sampled_loop`] does not cover. The
/// simulator is advanced (fly a copy to keep the original). Only the magnitude limits and the
/// rate limits ([`crate::ActuatorDynamics`]) can switch: a rate-limited input that slews one
/// way and then the other every few steps is a limit cycle too. With ideal actuators the count
/// is 0 and only the envelope speaks.
pub fn preflight<T: Real>(sim: &mut Simulator<T>, steps: u64) -> Preflight {
    let counted_from = sim.sample().step + steps / 2;
    let limited = !matches!(sim.world().actuators, Actuators::Ideal) || sim.world().actuator_dynamics.is_some();
    let (mut thrust, mut rudder) = (SwitchCounter::default(), SwitchCounter::default());
    let mut outcome =
        Preflight { steps_flown: 0, steps_planned: steps, diverged: None, limit_switches: 0, switching_input: "" };
    for _ in 0..steps {
        match sim.step() {
            Ok(sample) => {
                outcome.steps_flown += 1;
                if limited && sample.step > counted_from {
                    let Saturation { thrust: t, rudder: r } = sample.saturation;
                    thrust.observe(t, sample.step);
                    rudder.observe(r, sample.step);
                }
            }
            Err(Error::Diverged { step, t_s, what, value }) => {
                outcome.diverged = Some((step, t_s, what, value));
                break;
            }
            Err(_) => {
                let s = sim.sample();
                outcome.diverged = Some((s.step + 1, s.t_s, "step failed", f64::NAN));
                break;
            }
        }
    }
    if thrust.switches >= rudder.switches {
        outcome.limit_switches = thrust.switches;
        outcome.switching_input = if thrust.switches > 0 { "thrust" } else { "" };
    } else {
        outcome.limit_switches = rudder.switches;
        outcome.switching_input = "rudder";
    }
    outcome
}

/// The conditions of `autopilot` on its line in the constant current `current_m_s`, run at the
/// step `dt_s` with `sampling` on `plant`: the continuous-time ones ([`Autopilot::check`]), for
/// the hand-position controller in hold sampling the outer-loop ones `sampled_x`, `sampled_y`
/// ([`check_conditions_sampled`]), and `sampled_loop`: the spectral radius of the whole loop's
/// one-step map at its equilibrium ([`sampled_loop`]) at the step `(1 + SAMPLED_STEP_MARGIN)
/// dt_s`, which holds if the equilibrium was found and the radius is `< 1` (the margin is on
/// the step for the reason [`SAMPLED_STEP_MARGIN`] gives). Local: the transient from a start
/// is the pre-flight's ([`add_preflight`]).
///
/// [`ConditionReport::largest_stable_dt_s`] is the largest step at which every sampled
/// condition holds (margin included).
pub fn check_sampled<T: Real>(
    plant: &Plant<T>,
    autopilot: &Autopilot<T>,
    current_m_s: Vector2<T>,
    dt_s: T,
    sampling: Sampling,
) -> Result<ConditionReport<T>, Error> {
    positive("dt (s)", dt_s)?;
    let margin: T = c(SAMPLED_STEP_MARGIN);
    let mut report = match (autopilot, sampling) {
        (Autopilot::HandPosition(controller), Sampling::Hold) => check_conditions_sampled(controller, current_m_s, dt_s)?,
        _ => autopilot.check(current_m_s)?,
    };
    let at_margin = sampled_loop(plant, autopilot, current_m_s, dt_s * (T::one() + margin), sampling)?;
    let description = match sampling {
        Sampling::Hold => "spectral radius of the whole sampled loop (vessel, l, gains; f held over (1 + margin) dt) at its equilibrium, < 1",
        Sampling::Continuous => "spectral radius of the whole loop integrated by RK4 over (1 + margin) dt at its equilibrium, < 1",
    };
    report.push(
        Condition::new("sampled_loop", "linearised one-step map", description, at_margin.spectral_radius, Relation::Less, T::one())
            .decided(at_margin.equilibrium_found && at_margin.spectral_radius < T::one()),
    );
    // From a step far below any loop's fastest rate (that of the outer loop's own bound, or
    // 1 ms), up to where the whole loop loses stability.
    let smallest = report.largest_stable_dt_s.map_or(c(1e-3), |dt| dt.min(c(1e-3)) * c(0.5));
    let whole = largest_stable_loop_dt_s(plant, autopilot, current_m_s, sampling, smallest, margin)?;
    report.largest_stable_dt_s = match (report.largest_stable_dt_s, whole) {
        (Some(a), Some(b)) => Some(a.min(b)),
        (None, b) if !matches!((autopilot, sampling), (Autopilot::HandPosition(_), Sampling::Hold)) => b,
        _ => None,
    };
    Ok(report)
}

/// Adds the pre-flight's conditions to `report`: `"preflight_envelope"` (the run stayed inside
/// the simulator's envelope for every step planned: value the steps flown, bound the steps
/// planned) and `"preflight_inputs"` (no applied input switched between its limits more than
/// [`MAX_LIMIT_SWITCHES`] times, each switch within [`CHATTER_STEPS`] steps).
pub fn add_preflight<T: Real>(report: &mut ConditionReport<T>, preflight: &Preflight) {
    let flown: T = c(preflight.steps_flown as f64);
    let planned: T = c(preflight.steps_planned as f64);
    report.push(
        Condition::new(
            "preflight_envelope",
            "pre-flight run from the start",
            "the start flown for the pre-flight's steps stays inside the run's envelope and finite: steps flown = steps planned",
            flown,
            Relation::Greater,
            planned - T::one(),
        )
        .decided(preflight.stayed_inside()),
    );
    report.push(
        Condition::new(
            "preflight_inputs",
            "pre-flight run from the start",
            "in the pre-flight's second half no applied input switches from one limit to the other (within 5 steps) more than 10 times: the inputs do not oscillate between their limits",
            c(f64::from(preflight.limit_switches)),
            Relation::Less,
            c(f64::from(MAX_LIMIT_SWITCHES) + 1.0),
        )
        .decided(preflight.inputs_settled()),
    );
}
