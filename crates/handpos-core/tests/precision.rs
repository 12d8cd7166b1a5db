//! The crate is generic over the float type: f32 and f64 runs of the case study agree to
//! what f32 can resolve, derived below.

mod common;

use handpos_core::{Mode, Sampling};

#[test]
fn f32_and_f64_case_study_agree_within_the_dead_band_of_the_f32_integral_states() {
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
        // The plant sums its positions with compensation in f32 (Simulator::new), so they do
        // not drift. What f32 cannot do is integrate a small error into a large integral
        // state: at steady state k_I int e_y = k_v V_y gives int e_y = 10 * 0.16 / 0.007 =
        // 229 m s, whose f32 spacing is 2^-16 m s; a trapezoid increment e dt below half of
        // that is lost, so the cross error can rest anywhere in |e| < 2^-17 / dt = 7.6e-4 m,
        // and the loop's balance k_p e + k_I int e = k_v V then moves the estimate by up to
        // (k_p / k_v) 7.6e-4 = 3.8e-5 m/s. Measured: 7.0e-4 m and 3.6e-5 m/s. The bounds are
        // twice the dead band (before the compensation the estimate was off by 1.5e-3 m/s and
        // positions by 0.027 m).
        let dead_band_m = 0.5 * 2f64.powi(-16) / 0.01;
        assert!(worst_pos < 2.0 * dead_band_m, "{sampling:?}: worst position gap {worst_pos} m");
        assert!(worst_psi < 1e-4, "{sampling:?}: worst heading gap {worst_psi} rad");
        let bias_m_s = 2.0 * (0.5 / 10.0) * dead_band_m;
        let (ea, eb) = (a.sample().output.current_estimate_m_s.unwrap(), b.sample().output.current_estimate_m_s.unwrap());
        let gap = (ea - eb.cast::<f64>()).abs().max();
        assert!(gap < bias_m_s, "{sampling:?}: estimates {ea:?} vs {eb:?}: gap {gap} m/s");
    }
}
