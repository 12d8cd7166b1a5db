//! The paper's case study (Section VII), shared by the integration tests.
#![allow(dead_code)]

use handpos_core::nalgebra::{Vector2, Vector3, Vector6};
use handpos_core::{Controller, Gains, Line, Mode, Real, Sampling, Simulator, Vessel, VesselState};

/// Case study: LAUV, l = 1 m, kv = 10, kp = 0.5, kI = 0.007, u_d = 1 m/s along x, current
/// (-0.05, 0.16) m/s, h(0) = (-10, 50) m, psi(0) = 45 deg, from rest.
pub const CURRENT: [f64; 2] = [-0.05, 0.16];
pub const HAND0: [f64; 2] = [-10.0, 50.0];

pub fn c<T: Real>(x: f64) -> T {
    handpos_core::nalgebra::convert(x)
}

pub fn paper_controller<T: Real>(speed_m_s: f64, mode: Mode) -> Controller<T> {
    let vessel = Vessel::<T>::lauv().expect("LAUV preset is valid");
    let line = Line::along_x(c(speed_m_s)).expect("valid line");
    Controller::new(&vessel, line, c(1.0), Gains::uniform(c(0.5), c(10.0), c(0.007)), mode)
        .expect("valid controller")
}

/// Initial pivot point from h(0): p = h - l (cos psi, sin psi), l = 1 m.
pub fn paper_initial<T: Real>() -> VesselState<T> {
    let psi = 45f64.to_radians();
    VesselState {
        position_m: Vector2::new(c(HAND0[0] - psi.cos()), c(HAND0[1] - psi.sin())),
        heading_rad: c(psi),
        velocity: Vector3::zeros(),
    }
}

pub fn paper_simulator<T: Real>(dt_s: f64, sampling: Sampling, mode: Mode) -> Simulator<T> {
    Simulator::new(
        Vessel::lauv().unwrap(),
        paper_controller(1.0, mode),
        Vector2::new(c(CURRENT[0]), c(CURRENT[1])),
        paper_initial(),
        c(dt_s),
        sampling,
        0.0,
    )
    .expect("valid simulator")
}

/// The reference run (tests/data/case-study-reference.csv, inside the crate so that the packaged
/// crate's tests find it): rows of
/// t,x,y,psi,u_r,v_r,r,hx,hy,eI_x,eI_y,tau_u,tau_r.
pub fn reference_rows() -> Vec<[f64; 13]> {
    let text = include_str!("../data/case-study-reference.csv");
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with('t'))
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            v.try_into().unwrap()
        })
        .collect()
}

/// The proptest configuration of this crate's property tests: `cases` cases from a fixed seed,
/// so that a run of CI tries the same inputs as the run before it and cannot fail by luck
/// alone; `HANDPOS_PROPTEST_SEED=<n>` or `=random` explores other inputs. Counterexamples
/// become named tests, not `proptest-regressions` files.
pub fn proptest_config(cases: u32) -> proptest::test_runner::Config {
    use proptest::test_runner::{Config, RngSeed};
    let seed = match std::env::var("HANDPOS_PROPTEST_SEED").as_deref() {
        Ok("random") => RngSeed::Random,
        Ok(n) => RngSeed::Fixed(n.parse().unwrap_or(2016)),
        Err(_) => RngSeed::Fixed(2016),
    };
    Config { cases, rng_seed: seed, failure_persistence: None, ..Config::default() }
}

/// A plant the controller does not own, as an autopilot's tests would fly it: the LAUV's
/// `Vessel::derivative` by RK4 at 0.01 s with the input held, in the paper's current.
pub struct HeldPlant {
    vessel: Vessel<f64>,
    y: Vector6<f64>,
}

impl HeldPlant {
    pub const DT_S: f64 = 0.01;

    pub fn new(state: VesselState<f64>) -> Self {
        Self { vessel: Vessel::lauv().unwrap(), y: state.to_vector() }
    }

    pub fn state(&self) -> VesselState<f64> {
        VesselState::from_vector(&self.y)
    }

    pub fn advance(&mut self, f: &Vector2<f64>) {
        let (v, c) = (&self.vessel, Vector2::new(CURRENT[0], CURRENT[1]));
        self.y = handpos_core::rk4::rk4_step(|_, y| v.derivative(y, f, &c), 0.0, &self.y, Self::DT_S);
    }
}

/// A 55 kg rudder-steered USV, given about its centre (not its pivot point), for tests that
/// must hold for a vessel other than the LAUV. Its numbers are a plausible small craft's, not
/// a published model's: M = M_RB + M_A (m = 55 kg, X_udot = -5, Y_vdot = -45,
/// Iz - N_rdot = 25 kg m^2), D = -[[X_u, 0, 0], [0, Y_v, Y_r], [0, N_v, N_r]] with the LAUV's
/// signs, and a rudder making 60 N of sway force per rad at u = 1 m/s, 1 m behind the centre.
/// Limits for it: thrust 0 to 60 N, rudder +-30 deg.
pub fn usv<T: Real>() -> Vessel<T> {
    use handpos_core::nalgebra::{Matrix3, Matrix3x2};
    use handpos_core::Frame;
    let mass = Matrix3::new(c(60.0), c(0.0), c(0.0), c(0.0), c(100.0), c(0.0), c(0.0), c(0.0), c(25.0));
    let damping = Matrix3::new(c(8.0), c(0.0), c(0.0), c(0.0), c(50.0), c(-8.0), c(0.0), c(4.0), c(25.0));
    let actuation = Matrix3x2::new(c(1.0), c(0.0), c(0.0), c(60.0), c(0.0), c(-60.0));
    Vessel::from_matrices(mass, damping, actuation, Frame::Centre).expect("the test USV is a valid vessel")
}
pub const USV_THRUST_N: [f64; 2] = [0.0, 60.0];
pub const USV_RUDDER_DEG: f64 = 30.0;
