//! A counting global allocator shows that stepping allocates nothing (this test binary has the
//! allocator to itself). Only allocations made by the test's own thread while it measures are
//! counted: the test harness's other threads allocate when they like (CI saw 4 such
//! allocations in one run), and they are not the code under test.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

use handpos_core::nalgebra::Vector2;
use handpos_core::{Mode, Sampling};

struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    // const-initialised, so reading it never allocates.
    static MEASURING: Cell<bool> = const { Cell::new(false) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if MEASURING.with(Cell::get) {
            ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn stepping_and_updating_allocate_nothing() {
    for sampling in [Sampling::Hold, Sampling::Continuous] {
        for mode in [Mode::Tracking, Mode::PathFollowing] {
            let mut sim = common::paper_simulator::<f64>(0.01, sampling, mode);
            let mut ctrl = common::paper_controller::<f32>(1.0, mode);
            let state = common::paper_initial::<f32>();
            // One warm-up step each, so that any one-time lazy set-up of the platform (none is
            // known) is not taken for a per-step allocation.
            sim.step().unwrap();
            ctrl.update(-1.0, &state).unwrap();
            let before = ALLOCATIONS.load(Ordering::SeqCst);
            MEASURING.with(|m| m.set(true));
            let mut sum = 0.0;
            for i in 0..1000 {
                sum += sim.step().unwrap().output.tau.x;
                sum += ctrl.update(i as f64 * 0.01, &state).unwrap().tau.x as f64;
            }
            let _ = handpos_core::check_conditions(&ctrl, Vector2::new(-0.05, 0.16)).unwrap();
            let sampled = handpos_core::check_conditions_sampled(&ctrl, Vector2::new(-0.05, 0.16), 0.01).unwrap();
            let mut monitor = handpos_core::verdict::ConvergenceMonitor::new(
                Default::default(), mode, sampled.steady_state.heading_rad, 0.0, 1.0).unwrap();
            monitor.observe(0.95, Vector2::zeros(), 0.0, 0.0);
            assert!(sampled.conditions().len() == 14 && monitor.verdict().samples_judged == 1);
            MEASURING.with(|m| m.set(false));
            let after = ALLOCATIONS.load(Ordering::SeqCst);
            assert!(sum.is_finite());
            assert_eq!(after - before, 0, "{sampling:?} {mode:?}: {} allocations in 1000 steps", after - before);
        }
    }
}
