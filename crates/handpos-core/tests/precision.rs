//! The crate is generic over the float type: f32 and f64 runs of the case study agree to
//! what f32 can resolve.

mod common;

use handpos_core::{Mode, Sampling};

#[test]
fn f32_and_f64_case_study_agree_within_the_rounding_of_f32_positions() {
    for sampling in [Sampling::Hold, Sampling::Continuous] {
        let mut a = common::paper_simulator::<f64>(0.01, sampling, Mode::Tracking);
        let mut b = common::paper_simulator::<f32>(0.01, sampling, Mode::Tracking);
        let n = a.steps_for(600.0).unwrap();
        let mut worst_pos = 0.0f64;
        let mut worst_psi = 0.0f64;
        for _ in 0..n {
            let (sa, sb) = (a.step().unwrap(), b.step().unwrap());
            let dp = (sa.state.position_m - sb.state.position_m.cast::<f64>()).norm();
            worst_pos = worst_pos.max(dp);
            worst_psi = worst_psi.max((sa.state.heading_rad - sb.state.heading_rad as f64).abs());
        }
        // Positions reach 600 m, where one f32 ulp is 6e-5 m and each 0.01 s step adds about
        // 0.01 m: every step rounds the position by up to half an ulp, 60,000 times over. The
        // loop is exponentially stable, so these roundings do not grow without bound; measured
        // here they stay near 0.03 m, i.e. 4e-5 of the distance run (about 400 f32 epsilons).
        let scale = 600.0;
        assert!(worst_pos < 1e-4 * scale, "{sampling:?}: worst position gap {worst_pos} m");
        assert!(worst_psi < 1e-3, "{sampling:?}: worst heading gap {worst_psi} rad");
        // The f32 plant itself drifts: each position increment (0.01 m a step) is rounded to the
        // f32 grid, up to half an ulp (3e-5 m at 600 m) per step, a bias of up to
        // 3e-5 m / 0.01 s = 3e-3 m/s that the integral states rightly see as current.
        let bias_m_s = 0.5 * scale * f32::EPSILON as f64 / 0.01;
        let (ea, eb) = (a.sample().output.current_estimate_m_s.unwrap(), b.sample().output.current_estimate_m_s.unwrap());
        let gap = (ea - eb.cast::<f64>()).abs().max();
        assert!(gap < bias_m_s, "{sampling:?}: estimates {ea:?} vs {eb:?}: gap {gap} m/s");
    }
}
