//! The curved paths of src/path.rs against what is known of them independently: finite
//! differences of the positions (tangent, curvature, the time reference's derivatives), the
//! closed forms of circles and of rounded corners, a Catmull-Rom spline evaluated here by the
//! Barry-Goldman pyramid (not the Hermite form of the crate) and its length as a 10^5-segment
//! polyline, and a brute-force dense search for the nearest point.

mod alloc_count;

use std::f64::consts::PI;

use alloc_count::allocations_during;
use handpos_core::nalgebra::Vector2;
use handpos_core::path::{yaw_rate_for_curvature_rad_s, MAX_PATH_POINTS, SPLINE_INTERVALS};
use handpos_core::{
    AnyPath, Arc, CatmullRom, Circle, Error, OwnedPath, Path, PathReference, PathSpec, PieceKind, RoundedLeg, RoundedWaypoints, Segment, Spline,
    SplinePiece,
};

fn v(x: f64, y: f64) -> Vector2<f64> {
    Vector2::new(x, y)
}

/// A lawnmower with an acute and a shallow corner besides the right angles.
fn corner_points() -> Vec<Vector2<f64>> {
    vec![v(0.0, 0.0), v(100.0, 0.0), v(100.0, 40.0), v(0.0, 40.0), v(20.0, 75.0), v(80.0, 80.0), v(140.0, 60.0)]
}

/// Points for a spline: uneven spacing and turns both ways.
fn spline_points() -> Vec<Vector2<f64>> {
    vec![v(0.0, 0.0), v(40.0, 10.0), v(70.0, 45.0), v(60.0, 90.0), v(100.0, 120.0), v(160.0, 110.0), v(170.0, 60.0)]
}

/// Arc lengths strictly inside each piece (at 1/8 ... 7/8 of it), away from the joints where
/// the curvature may jump, plus some beyond the ends of an open path.
fn interior_samples<P: Path<f64>>(path: &P) -> Vec<f64> {
    let mut out = Vec::new();
    for i in 0..path.piece_count() {
        let piece = path.piece(i).unwrap();
        if piece.length_m < 1e-2 {
            continue;
        }
        for k in 1..8 {
            out.push(piece.s_start_m + piece.length_m * k as f64 / 8.0);
        }
    }
    if !path.is_closed() {
        out.extend([-7.0, path.length_m() + 5.0]);
    } else {
        out.extend([path.length_m() * 1.3, -path.length_m() * 2.4]);
    }
    out
}

/// tangent = dp/ds, |tangent| = 1, curvature = dchi/ds (central differences, h = 1e-6), the
/// tangent at the course's angle, on the samples of `interior_samples`.
fn check_derivatives<P: Path<f64>>(name: &str, path: &P) {
    let h = 1e-6;
    let samples = interior_samples(path);
    assert!(samples.len() > 8, "{name}");
    for s in samples {
        let p = path.point_at(s);
        assert_eq!(p.s_m, s);
        assert!((p.tangent.norm() - 1.0).abs() < 1e-12, "{name} s = {s}: |t| = {}", p.tangent.norm());
        let (before, after) = (path.point_at(s - h), path.point_at(s + h));
        let dp_ds = (after.position_m - before.position_m) / (2.0 * h);
        // Rounding of positions of ~200 m over 2e-6: 1e-8.
        assert!((dp_ds - p.tangent).norm() < 1e-7, "{name} s = {s}: dp/ds {dp_ds:?} vs tangent {:?}", p.tangent);
        let dchi_ds = (after.course_rad - before.course_rad) / (2.0 * h);
        assert!((dchi_ds - p.curvature_1_m).abs() < 1e-6, "{name} s = {s}: dchi/ds {dchi_ds} vs curvature {}", p.curvature_1_m);
        let (sin, cos) = p.course_rad.sin_cos();
        assert!((p.tangent - v(cos, sin)).norm() < 1e-12, "{name} s = {s}: course {} vs tangent {:?}", p.course_rad, p.tangent);
        // dt/ds = kappa n: the normal is to starboard (+90 deg) and the sign of kappa that of the turn.
        let dt_ds = (after.tangent - before.tangent) / (2.0 * h);
        assert!((dt_ds - p.normal() * p.curvature_1_m).norm() < 1e-6, "{name} s = {s}: dt/ds {dt_ds:?}");
    }
}

/// The time reference: p_d' by differences of p_d, p_d'' by differences of p_d', and
/// |p_d'| = u_d.
fn check_reference<P: Path<f64> + Copy>(name: &str, path: P) {
    let speed = 1.3;
    let reference = PathReference::new(path, speed, 2.0, 10.0).unwrap();
    let h = 1e-6;
    for s in interior_samples(&path) {
        let t = 10.0 + (s - 2.0) / speed;
        let r = reference.reference_at(t);
        assert!((r.point.s_m - s).abs() < 1e-12, "{name}");
        assert!((r.velocity_m_s.norm() - speed).abs() < 1e-12, "{name}");
        let (before, after) = (reference.reference_at(t - h), reference.reference_at(t + h));
        let dp = (after.point.position_m - before.point.position_m) / (2.0 * h);
        assert!((dp - r.velocity_m_s).norm() < 2e-7, "{name} s = {s}: dp/dt {dp:?} vs {:?}", r.velocity_m_s);
        let dv = (after.velocity_m_s - before.velocity_m_s) / (2.0 * h);
        assert!((dv - r.acceleration_m_s2).norm() < 2e-6, "{name} s = {s}: dv/dt {dv:?} vs {:?}", r.acceleration_m_s2);
    }
}

/// The positions `p(s) + e n(s)` inside the tube (`|e|` up to 0.6 of the smallest radius, and
/// at most 6 m) project back to `s` from a hint 2.5 m off within a 10 m window; a brute-force
/// search of the window on a 1 cm grid finds no nearer point.
fn check_nearest<P: Path<f64>>(name: &str, path: &P) {
    let tube = (0.6 * path.min_radius_m()).min(6.0);
    let mut checked = 0;
    for s in interior_samples(path) {
        for e in [-tube, -0.3 * tube, 0.0, 0.5 * tube, tube] {
            let p = path.point_at(s);
            let h = p.position_m + p.normal() * e;
            for hint in [s - 2.5, s + 2.5] {
                let got = path.nearest(&h, hint, 10.0);
                assert!(got.converged, "{name} s = {s}, e = {e}: not converged");
                assert!((got.point.s_m - s).abs() < 1e-7, "{name} s = {s}, e = {e}, hint {hint}: projected to {}", got.point.s_m);
                assert!((got.cross_track_m - e).abs() < 1e-7, "{name} s = {s}: cross-track {} vs {e}", got.cross_track_m);
                let distance = (got.point.position_m - h).norm();
                checked += 1;
                if hint > s {
                    continue; // (the brute force once per sample: it is slow in a debug build)
                }
                let brute = (0..=2_000)
                    .map(|k| (path.point_at(hint - 10.0 + k as f64 * 1e-2).position_m - h).norm())
                    .fold(f64::INFINITY, f64::min);
                assert!(distance <= brute + 1e-9, "{name} s = {s}, e = {e}: {distance} m, brute force {brute} m");
                // And the brute force finds it to within its grid: (1 cm)^2 / (2 (R - e)) or so.
                assert!(brute - distance < 1e-4, "{name} s = {s}, e = {e}: {distance} vs {brute}");
            }
        }
    }
    assert!(checked > 50, "{name}: {checked}");
}

// ---------------------------------------------------------------------------------------------
// Straight segments, arcs and circles

#[test]
fn a_segment_is_a_straight_line_at_its_course() {
    let seg = Segment::new(v(3.0, -4.0), v(3.0 + 30.0, -4.0 + 40.0)).unwrap();
    assert_eq!(seg.length_m(), 50.0);
    let p = seg.point_at(10.0);
    assert!((p.position_m - v(9.0, 4.0)).norm() < 1e-14);
    assert!((p.course_rad - (40.0f64).atan2(30.0)).abs() < 1e-15);
    assert_eq!(p.curvature_1_m, 0.0);
    check_derivatives("segment", &seg);
    check_reference("segment", seg);
    check_nearest("segment", &seg);
    assert!(Segment::new(v(1.0, 1.0), v(1.0, 1.0)).is_err());
    assert!(Segment::along(v(0.0, 0.0), 0.3, 0.0).is_err());
}

#[test]
fn an_arc_is_at_its_closed_form_positions() {
    let centre = v(20.0, -5.0);
    let radius = 12.5;
    for (clockwise, sign) in [(true, 1.0), (false, -1.0)] {
        let theta0 = 0.7;
        let arc = Arc::new(centre, radius, theta0, 2.0, clockwise).unwrap();
        assert!((arc.length_m() - 2.0 * radius).abs() < 1e-13);
        let start = centre + v(theta0.cos(), theta0.sin()) * radius;
        for k in 0..=40 {
            let s = arc.length_m() * k as f64 / 40.0;
            let p = arc.point_at(s);
            // On the circle, at the chord 2 R sin(s / 2R) from the start, on the side of the turn.
            assert!(((p.position_m - centre).norm() - radius).abs() < 1e-12);
            let chord = p.position_m - start;
            assert!((chord.norm() - 2.0 * radius * (s / (2.0 * radius)).sin()).abs() < 1e-12, "s = {s}");
            let start_tangent = arc.point_at(0.0).tangent;
            let cross = start_tangent.x * chord.y - start_tangent.y * chord.x;
            if s > 0.0 {
                assert!(cross * sign > 0.0, "clockwise {clockwise}: the arc bends to the wrong side at s = {s}");
            }
            assert!((p.curvature_1_m - sign / radius).abs() < 1e-15);
        }
        check_derivatives("arc", &arc);
        check_reference("arc", arc);
        check_nearest("arc", &arc);
    }
    // From north of the centre, a quarter turn clockwise (seen from above, north up) ends east of
    // it heading south; counter-clockwise, west of it heading south.
    let cw = Arc::new(v(0.0, 0.0), 10.0, 0.0, PI / 2.0, true).unwrap();
    let end = cw.point_at(cw.length_m());
    assert!((end.position_m - v(0.0, 10.0)).norm() < 1e-13 && (end.tangent - v(-1.0, 0.0)).norm() < 1e-13);
    assert!((cw.point_at(0.0).tangent - v(0.0, 1.0)).norm() < 1e-15, "starts heading east");
    let ccw = Arc::new(v(0.0, 0.0), 10.0, 0.0, PI / 2.0, false).unwrap();
    let end = ccw.point_at(ccw.length_m());
    assert!((end.position_m - v(0.0, -10.0)).norm() < 1e-13 && (end.tangent - v(-1.0, 0.0)).norm() < 1e-13);
    for bad in [Arc::new(v(0.0, 0.0), 0.0, 0.0, 1.0, true), Arc::new(v(0.0, 0.0), 1.0, 0.0, 7.0, true), Arc::new(v(0.0, 0.0), 1.0, 0.0, -1.0, true)] {
        assert!(matches!(bad, Err(Error::InvalidParameter { .. })), "{bad:?}");
    }
}

#[test]
fn a_circle_turns_exactly_once_per_lap() {
    for (clockwise, sign) in [(true, 1.0), (false, -1.0)] {
        let circle = Circle::new(v(-3.0, 8.0), 30.0, 1.1, clockwise).unwrap();
        let lap = circle.length_m();
        assert!((lap - 2.0 * PI * 30.0).abs() < 1e-12);
        assert!(circle.is_closed());
        for s in [0.0, 17.0, -40.0, 5.5 * lap] {
            let (a, b) = (circle.point_at(s), circle.point_at(s + lap));
            assert!((b.course_rad - a.course_rad - sign * 2.0 * PI).abs() < 1e-12, "one turn per lap");
            assert!((b.position_m - a.position_m).norm() < 1e-11, "the same point a lap later");
            let three = circle.point_at(s + 3.0 * lap);
            assert!((three.course_rad - a.course_rad - sign * 6.0 * PI).abs() < 1e-11);
        }
        // The course never jumps: over a lap in 1 mm steps it changes by kappa ds each step.
        let mut prev = circle.point_at(0.0).course_rad;
        for k in 1..=(lap * 1000.0) as usize {
            let now = circle.point_at(k as f64 * 1e-3).course_rad;
            assert!((now - prev - sign * 1e-3 / 30.0).abs() < 1e-12);
            prev = now;
        }
        check_derivatives("circle", &circle);
        check_reference("circle", circle);
        check_nearest("circle", &circle);
        // The reference's acceleration is centripetal: u^2 / R towards the centre; its course
        // turns at r = U kappa.
        let reference = PathReference::new(circle, 1.0, 0.0, 0.0).unwrap();
        for t in [0.0, 33.0, 1000.0] {
            let r = reference.reference_at(t);
            let inward = (circle.centre_m() - r.point.position_m) / 30.0;
            assert!((r.acceleration_m_s2 - inward * (1.0 / 30.0)).norm() < 1e-14);
            let rate = (reference.reference_at(t + 1e-3).point.course_rad - reference.reference_at(t - 1e-3).point.course_rad) / 2e-3;
            assert!((rate - yaw_rate_for_curvature_rad_s(1.0, r.point.curvature_1_m)).abs() < 1e-10);
            assert!((rate - sign / 30.0).abs() < 1e-10);
        }
        // Projection picks the lap nearest the hint.
        let h = circle.point_at(10.0).position_m * 1.0;
        let got = circle.nearest(&h, 10.0 + 2.0 * lap + 3.0, 1.0);
        assert!((got.point.s_m - (10.0 + 2.0 * lap)).abs() < 1e-9, "{}", got.point.s_m);
    }
    let piece = Circle::new(v(0.0, 0.0), 30.0, 0.0, true).unwrap().piece(0).unwrap();
    assert_eq!(piece.kind, PieceKind::Arc);
    assert!((piece.min_radius_m() - 30.0).abs() < 1e-12 && (piece.yaw_rate_rad_s(1.5) - 0.05).abs() < 1e-15);
}

// ---------------------------------------------------------------------------------------------
// Rounded corners

/// The turn at each inner waypoint by the dot and cross products of the legs (not atan2).
fn turns(points: &[Vector2<f64>]) -> Vec<f64> {
    (1..points.len() - 1)
        .map(|i| {
            let (a, b) = ((points[i] - points[i - 1]).normalize(), (points[i + 1] - points[i]).normalize());
            let angle = a.dot(&b).clamp(-1.0, 1.0).acos();
            if a.x * b.y - a.y * b.x >= 0.0 { angle } else { -angle }
        })
        .collect()
}

#[test]
fn rounded_corners_are_arcs_tangent_to_both_legs() {
    let points = corner_points();
    let radius = 8.0;
    let mut table = [RoundedLeg::default(); 10];
    let path = RoundedWaypoints::new(&points, radius, &mut table).unwrap();
    let turns = turns(&points);
    // Length: the polyline's less 2 R tan(a/2) - R a per corner.
    let polyline: f64 = points.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
    let saved: f64 = turns.iter().map(|a| 2.0 * radius * (a.abs() / 2.0).tan() - radius * a.abs()).sum();
    assert!((path.length_m() - (polyline - saved)).abs() < 1e-11, "{} vs {}", path.length_m(), polyline - saved);
    assert_eq!(path.piece_count(), 2 * (points.len() - 1) - 1);
    assert!((path.min_radius_m() - radius).abs() < 1e-12);
    for (k, turn) in turns.iter().enumerate() {
        let corner = path.piece(2 * k + 1).unwrap();
        assert_eq!(corner.kind, PieceKind::Corner { waypoint: k + 1 });
        assert!((corner.length_m - radius * turn.abs()).abs() < 1e-12);
        let waypoint = points[k + 1];
        let (leg_in, leg_out) = ((waypoint - points[k]).normalize(), (points[k + 2] - waypoint).normalize());
        let tangent_m = radius * (turn.abs() / 2.0).tan();
        let (start, end) = (path.point_at(corner.s_start_m), path.point_at(corner.s_start_m + corner.length_m));
        // Starts on the incoming leg at the tangent length before the waypoint, along it; ends on
        // the outgoing leg at the tangent length after it, along that.
        assert!((start.position_m - (waypoint - leg_in * tangent_m)).norm() < 1e-11, "corner {}", k + 1);
        assert!((end.position_m - (waypoint + leg_out * tangent_m)).norm() < 1e-11, "corner {}", k + 1);
        assert!((start.tangent - leg_in).norm() < 1e-12 && (end.tangent - leg_out).norm() < 1e-12, "corner {}", k + 1);
        // Its middle passes the waypoint at R (1/cos(a/2) - 1), turning to the side of the turn.
        let middle = path.point_at(corner.s_start_m + corner.length_m / 2.0);
        assert!(((middle.position_m - waypoint).norm() - radius * (1.0 / (turn / 2.0).cos() - 1.0)).abs() < 1e-11);
        assert!((middle.curvature_1_m - turn.signum() / radius).abs() < 1e-15);
    }
    // Continuity of position and tangent at every joint, from the float below to the one above.
    for i in 1..path.piece_count() {
        let s = path.piece(i).unwrap().s_start_m;
        let (below, above) = (path.point_at(s * (1.0 - f64::EPSILON)), path.point_at(s * (1.0 + f64::EPSILON)));
        assert!((below.position_m - above.position_m).norm() < 1e-12, "joint {i} at s = {s}");
        assert!((below.tangent - above.tangent).norm() < 1e-12, "joint {i} at s = {s}");
        assert!((below.course_rad - above.course_rad).abs() < 1e-12, "joint {i}: the course is continuous");
    }
    // The course is unwrapped: it ends at the first leg's course plus every turn.
    let end = path.point_at(path.length_m());
    assert!((end.course_rad - (turns.iter().sum::<f64>())).abs() < 1e-12);
    check_derivatives("rounded", &path);
    check_reference("rounded", path);
    check_nearest("rounded", &path);
}

#[test]
fn a_turn_radius_that_does_not_fit_is_refused_by_corner() {
    let points = corner_points();
    let mut table = [RoundedLeg::default(); 10];
    // Corner 4 (from (0, 40) to (20, 75) to (80, 80)) turns 55 deg between legs of 40.3 m and
    // 60.2 m: R tan(27.5 deg) <= 20.16 m needs R <= 38.7 m; corners 1-3 (90, 90, 120 deg, legs
    // of 40 m and 40.3 m) need R <= 20 m, 20 m and 11.6 m. At 15 m corner 3 is the first refused.
    let turns = turns(&points);
    let limit = |k: usize| {
        let (a, b) = ((points[k] - points[k - 1]).norm(), (points[k + 1] - points[k]).norm());
        0.5 * a.min(b) / (turns[k - 1].abs() / 2.0).tan()
    };
    assert!(limit(1) >= 15.0 && limit(2) >= 15.0 && limit(3) < 15.0);
    match RoundedWaypoints::new(&points, 15.0, &mut table) {
        Err(e @ Error::InvalidWaypoint { index: 3, value, .. }) => {
            assert_eq!(value, 15.0);
            assert!(e.to_string().contains("turn") && e.to_string().contains("index 3"), "{e}");
        }
        other => panic!("expected corner 3 refused, got {other:?}"),
    }
    // Just inside the limit fits, just beyond does not.
    let fits = limit(3) * (1.0 - 1e-9);
    assert!(RoundedWaypoints::new(&points, fits, &mut table).is_ok());
    assert!(RoundedWaypoints::new(&points, limit(3) * (1.0 + 1e-9), &mut table).is_err());
    // A reversal never fits; a radius <= 0 or NaN, a table too short, a repeated point are refused.
    let back = [v(0.0, 0.0), v(50.0, 0.0), v(10.0, 0.0)];
    assert!(matches!(RoundedWaypoints::new(&back, 0.1, &mut table), Err(Error::InvalidWaypoint { index: 1, .. })));
    for radius in [0.0, -1.0, f64::NAN] {
        assert!(RoundedWaypoints::new(&points, radius, &mut table).is_err());
    }
    assert!(matches!(RoundedWaypoints::new(&points, 5.0, &mut table[..5]), Err(Error::InvalidParameter { .. })));
    let repeated = [v(0.0, 0.0), v(5.0, 0.0), v(5.0, 0.0)];
    assert!(matches!(RoundedWaypoints::new(&repeated, 1.0, &mut table), Err(Error::InvalidWaypoint { index: 2, .. })));
}

#[test]
fn corners_that_fit_to_the_limit_meet_with_no_straight_between() {
    // A square's side of 10 m between two right-angled corners of R = 5 m: their tangent
    // lengths fill it, and the two quarter circles meet (a half circle of radius 5 m).
    for side in [10.0, 0.3, 7.1] {
        let points = [v(0.0, 0.0), v(side, 0.0), v(side, side), v(0.0, side)];
        let mut table = [RoundedLeg::default(); 3];
        let path = RoundedWaypoints::new(&points, side / 2.0, &mut table).unwrap();
        let middle = path.piece(2).unwrap();
        assert!(middle.length_m >= 0.0 && middle.length_m < 1e-14 * side, "{middle:?}");
        assert!((path.length_m() - (side / 2.0 + PI * side / 2.0 + side / 2.0)).abs() < 1e-13 * side);
        let top = path.point_at(side / 2.0 + PI * side / 4.0);
        assert!((top.position_m - v(side, side / 2.0)).norm() < 1e-13 * side && (top.tangent - v(0.0, 1.0)).norm() < 1e-13);
    }
}

#[test]
fn collinear_waypoints_round_to_the_straight_line() {
    let points = [v(0.0, 0.0), v(10.0, 10.0), v(30.0, 30.0)];
    let mut table = [RoundedLeg::default(); 2];
    let path = RoundedWaypoints::new(&points, 5.0, &mut table).unwrap();
    assert!((path.length_m() - 30.0 * 2f64.sqrt()).abs() < 1e-12);
    let p = path.point_at(20.0);
    assert!((p.position_m - v(20.0, 20.0) / 2f64.sqrt()).norm() < 1e-12 && p.curvature_1_m == 0.0);
    // No corner to report: the atan2 of the two legs may differ in the last bit, not the path.
    let nearly = [v(0.0, 0.0), v(0.1, 0.600_000_000_000_000_1), v(0.3, 1.799_999_999_999_999_8)]; // atan2 of the legs differ by 2.2e-16
    let mut nearly_table = [RoundedLeg::default(); 2];
    let nearly = RoundedWaypoints::new(&nearly, 5.0, &mut nearly_table).unwrap();
    assert_eq!(nearly.min_radius_m(), f64::INFINITY);
    let corner = path.piece(1).unwrap();
    assert_eq!((corner.kind, corner.length_m, corner.max_curvature_1_m), (PieceKind::Corner { waypoint: 1 }, 0.0, 0.0));
    assert_eq!(path.min_radius_m(), f64::INFINITY);
    // A path borrowed is the path.
    let reference = PathReference::new(&path, 2.0, 0.0, 0.0).unwrap();
    assert_eq!(reference.reference_at(3.0).point, path.point_at(6.0));
}

// ---------------------------------------------------------------------------------------------
// Splines

/// The Catmull-Rom curve by the Barry-Goldman pyramid: piece `i` at knot fraction `f` in
/// [0, 1], the end points reflected.
fn barry_goldman(points: &[Vector2<f64>], alpha: f64, i: usize, f: f64) -> Vector2<f64> {
    let n = points.len();
    let at = |k: isize| -> Vector2<f64> {
        if k < 0 {
            points[0] * 2.0 - points[1]
        } else if k as usize >= n {
            points[n - 1] * 2.0 - points[n - 2]
        } else {
            points[k as usize]
        }
    };
    let i = i as isize;
    let (p0, p1, p2, p3) = (at(i - 1), at(i), at(i + 1), at(i + 2));
    let t0 = 0.0;
    let t1 = t0 + (p1 - p0).norm().powf(alpha);
    let t2 = t1 + (p2 - p1).norm().powf(alpha);
    let t3 = t2 + (p3 - p2).norm().powf(alpha);
    let t = t1 + f * (t2 - t1);
    let lerp = |a: Vector2<f64>, b: Vector2<f64>, ta: f64, tb: f64| a * ((tb - t) / (tb - ta)) + b * ((t - ta) / (tb - ta));
    let (a1, a2, a3) = (lerp(p0, p1, t0, t1), lerp(p1, p2, t1, t2), lerp(p2, p3, t2, t3));
    let (b1, b2) = (lerp(a1, a2, t0, t2), lerp(a2, a3, t1, t3));
    lerp(b1, b2, t1, t2)
}

#[test]
fn a_spline_is_the_catmull_rom_curve_at_constant_speed() {
    let points = spline_points();
    for (kind, alpha) in [(CatmullRom::Centripetal, 0.5), (CatmullRom::Uniform, 0.0), (CatmullRom::Chordal, 1.0)] {
        let mut table = [SplinePiece::default(); 8];
        let spline = Spline::new(&points, kind, &mut table).unwrap();
        assert_eq!(spline.piece_count(), points.len() - 1);
        // Passes through its points.
        for (i, point) in points.iter().enumerate() {
            let s = if i + 1 < points.len() { spline.piece(i).unwrap().s_start_m } else { spline.length_m() };
            assert!((spline.point_at(s).position_m - point).norm() < 1e-11, "{kind:?} point {i}");
        }
        // The length, and the positions at the polyline's arc lengths, against the Barry-Goldman
        // curve as a polyline of 10^5 segments.
        let per_piece = 100_000 / (points.len() - 1);
        let mut length = 0.0;
        let mut worst_position = 0.0f64;
        for i in 0..points.len() - 1 {
            let mut prev = barry_goldman(&points, alpha, i, 0.0);
            for k in 1..=per_piece {
                let now = barry_goldman(&points, alpha, i, k as f64 / per_piece as f64);
                length += (now - prev).norm();
                prev = now;
                if k % 97 == 0 {
                    worst_position = worst_position.max((spline.point_at(length).position_m - now).norm());
                }
            }
        }
        // A polyline of chords of ~2.6 mm falls short by sum(kappa^2 ds^3 / 24): below 1e-9 of it.
        assert!((spline.length_m() - length).abs() < 1e-8 * length, "{kind:?}: {} vs polyline {length}", spline.length_m());
        assert!(worst_position < 1e-6, "{kind:?}: {worst_position} m from the Barry-Goldman curve");
        // C1 at the joints.
        for i in 1..spline.piece_count() {
            let s = spline.piece(i).unwrap().s_start_m;
            let (below, above) = (spline.point_at(s * (1.0 - f64::EPSILON)), spline.point_at(s * (1.0 + f64::EPSILON)));
            assert!((below.position_m - above.position_m).norm() < 1e-12, "{kind:?} joint {i}");
            assert!((below.tangent - above.tangent).norm() < 1e-10, "{kind:?} joint {i}");
            assert!((below.course_rad - above.course_rad).abs() < 1e-10, "{kind:?} joint {i}");
        }
        // Constant speed: |dp/ds| = 1 over a dense sample, by chords of 2e-4 m (their shortfall
        // kappa^2 h^2 / 6 is below 1e-10 here).
        let h = 1e-4;
        let mut worst_speed = 0.0f64;
        for k in 0..20_000 {
            let s = spline.length_m() * (k as f64 + 0.5) / 20_000.0;
            let chord = (spline.point_at(s + h).position_m - spline.point_at(s - h).position_m).norm() / (2.0 * h);
            worst_speed = worst_speed.max((chord - 1.0).abs());
        }
        assert!(worst_speed < 1e-9, "{kind:?}: |dp/ds| off 1 by {worst_speed}");
        // The largest curvature per piece against a dense sample of it.
        for i in 0..spline.piece_count() {
            let piece = spline.piece(i).unwrap();
            // (Up to just before its end: the end point is the next piece's start, where the
            // curvature jumps.)
            let dense = (0..=10_000)
                .map(|k| spline.point_at(piece.s_start_m + piece.length_m * (k as f64 / 10_000.0).min(1.0 - 1e-12)).curvature_1_m.abs())
                .fold(0.0, f64::max);
            assert!(piece.max_curvature_1_m >= dense * (1.0 - 1e-12), "{kind:?} piece {i}");
            assert!(piece.max_curvature_1_m <= dense * (1.0 + 1e-6), "{kind:?} piece {i}: {} vs {dense}", piece.max_curvature_1_m);
        }
        check_derivatives("spline", &spline);
        check_reference("spline", spline);
        if kind == CatmullRom::Centripetal {
            check_nearest("spline", &spline); // (once: the brute force is slow in a debug build)
        }
    }
}

#[test]
fn bad_spline_inputs_are_refused_by_name() {
    let points = spline_points();
    let mut table = [SplinePiece::default(); 8];
    assert!(matches!(Spline::new(&points, CatmullRom::Centripetal, &mut table[..3]), Err(Error::InvalidParameter { .. })));
    assert!(matches!(Spline::new(&points[..1], CatmullRom::Centripetal, &mut table), Err(Error::InvalidParameter { .. })));
    let mut nan = points.clone();
    nan[2].y = f64::NAN;
    assert!(matches!(Spline::new(&nan, CatmullRom::Centripetal, &mut table), Err(Error::InvalidWaypoint { index: 2, .. })));
    // A uniform spline through a tight cluster after a long leg loops (a cusp-like reversal);
    // the centripetal one through the same points does not.
    let cluster = [v(0.0, 0.0), v(100.0, 0.0), v(100.2, 0.3), v(100.0, 0.6), v(0.0, 0.6)];
    match Spline::new(&cluster, CatmullRom::Uniform, &mut table) {
        Err(e @ Error::InvalidWaypoint { .. }) => assert!(e.to_string().contains("cusp"), "{e}"),
        other => panic!("expected a cusp refused, got {other:?}"),
    }
    assert!(Spline::new(&cluster, CatmullRom::Centripetal, &mut table).is_ok());
}

#[test]
fn two_points_make_a_straight_spline() {
    let points = [v(1.0, 2.0), v(31.0, 42.0)];
    let mut table = [SplinePiece::default(); 1];
    let spline = Spline::new(&points, CatmullRom::Centripetal, &mut table).unwrap();
    assert!((spline.length_m() - 50.0).abs() < 1e-12);
    let p = spline.point_at(25.0);
    assert!((p.position_m - v(16.0, 22.0)).norm() < 1e-12 && p.curvature_1_m.abs() < 1e-15);
    assert_eq!(SPLINE_INTERVALS, 16);
}

// ---------------------------------------------------------------------------------------------
// Any path, f32, allocation

#[test]
fn any_path_dispatches_to_its_kind() {
    let points = corner_points();
    let mut table = [RoundedLeg::default(); 10];
    let rounded = RoundedWaypoints::new(&points, 8.0, &mut table).unwrap();
    let any = AnyPath::Rounded(rounded);
    for s in [-3.0, 0.0, 55.5, 140.0, 400.0] {
        assert_eq!(any.point_at(s), rounded.point_at(s));
    }
    assert_eq!(any.length_m(), rounded.length_m());
    assert_eq!(any.piece_count(), rounded.piece_count());
    assert_eq!(any.nearest(&v(50.0, 3.0), 45.0, 10.0), rounded.nearest(&v(50.0, 3.0), 45.0, 10.0));
    let circle = AnyPath::<f64>::Circle(Circle::new(v(0.0, 0.0), 30.0, 0.0, false).unwrap());
    assert!(circle.is_closed() && !any.is_closed());
}

#[test]
fn non_finite_arguments_give_non_finite_points_and_no_panic() {
    let corners = corner_points();
    let points = spline_points();
    let paths = [
        OwnedPath::new(PathSpec::Rounded { points_m: &corners, turn_radius_m: 8.0 }).unwrap(),
        OwnedPath::new(PathSpec::Spline { points_m: &points, kind: CatmullRom::Centripetal }).unwrap(),
        OwnedPath::new(PathSpec::Circle { centre_m: v(0.0, 0.0), radius_m: 3.0, start_angle_rad: 0.0, clockwise: true }).unwrap(),
        OwnedPath::new(PathSpec::Arc { centre_m: v(0.0, 0.0), radius_m: 3.0, start_angle_rad: 0.0, sweep_rad: 1.0, clockwise: true }).unwrap(),
        OwnedPath::new(PathSpec::Segment { start_m: v(0.0, 0.0), end_m: v(3.0, 0.0) }).unwrap(),
    ];
    for path in &paths {
        assert!(path.point_at(f64::NAN).position_m.x.is_nan());
        let _ = (path.point_at(f64::INFINITY), path.point_at(f64::NEG_INFINITY));
        let got = path.nearest(&v(1.0, 2.0), f64::NAN, 5.0);
        assert!(!got.converged, "{:?}", path.spec());
        let _ = path.nearest(&v(f64::NAN, 2.0), 1.0, 5.0);
        let _ = path.nearest(&v(1.0, 2.0), 1.0, f64::NAN);
        // A negative window is its magnitude.
        assert_eq!(path.nearest(&v(1.0, 2.0), 1.0, -5.0), path.nearest(&v(1.0, 2.0), 1.0, 5.0));
    }
    assert!(PathReference::new(paths[0].path(), 1.0, 0.0, f64::NAN).is_err());
    assert!(PathReference::new(paths[0].path(), 0.0, 0.0, 0.0).is_err());
    assert!(PathReference::new(paths[0].path(), 1.0, f64::INFINITY, 0.0).is_err());
}

#[test]
fn single_precision_paths_agree_with_double() {
    let points64 = spline_points();
    let points32: Vec<Vector2<f32>> = points64.iter().map(|p| p.cast::<f32>()).collect();
    let corners64 = corner_points();
    let corners32: Vec<Vector2<f32>> = corners64.iter().map(|p| p.cast::<f32>()).collect();
    let (mut s64, mut s32) = ([SplinePiece::<f64>::default(); 8], [SplinePiece::<f32>::default(); 8]);
    let (mut r64, mut r32) = ([RoundedLeg::<f64>::default(); 8], [RoundedLeg::<f32>::default(); 8]);
    let pairs: [(AnyPath<f64>, AnyPath<f32>); 4] = [
        (AnyPath::Spline(Spline::new(&points64, CatmullRom::Centripetal, &mut s64).unwrap()),
         AnyPath::Spline(Spline::new(&points32, CatmullRom::Centripetal, &mut s32).unwrap())),
        (AnyPath::Rounded(RoundedWaypoints::new(&corners64, 8.0, &mut r64).unwrap()),
         AnyPath::Rounded(RoundedWaypoints::new(&corners32, 8.0, &mut r32).unwrap())),
        (AnyPath::Circle(Circle::new(v(1.0, 2.0), 30.0, 0.5, true).unwrap()),
         AnyPath::Circle(Circle::new(Vector2::new(1.0f32, 2.0), 30.0, 0.5, true).unwrap())),
        (AnyPath::Arc(Arc::new(v(1.0, 2.0), 30.0, 0.5, 2.0, false).unwrap()),
         AnyPath::Arc(Arc::new(Vector2::new(1.0f32, 2.0), 30.0, 0.5, 2.0, false).unwrap())),
    ];
    for (a, b) in &pairs {
        assert!((a.length_m() - b.length_m() as f64).abs() < 1e-5 * a.length_m());
        for k in 0..=200 {
            let s = a.length_m() * k as f64 / 200.0;
            let (p, q) = (a.point_at(s), b.point_at(s as f32));
            assert!((p.position_m - q.position_m.cast::<f64>()).norm() < 2e-3, "{a:?} at {s}");
            assert!((p.tangent - q.tangent.cast::<f64>()).norm() < 1e-3 && (q.tangent.norm() - 1.0).abs() < 1e-5);
            let h = q.position_m + q.normal() * 1.5;
            let got = b.nearest(&h, s as f32 + 1.0, 5.0);
            assert!((got.point.s_m as f64 - s).abs() < 2e-3 && (got.cross_track_m - 1.5).abs() < 2e-3, "{s}: {got:?}");
        }
    }
}

#[test]
fn building_and_evaluating_paths_allocates_nothing() {
    let points = spline_points();
    let corners = corner_points();
    let mut splines = [SplinePiece::default(); 8];
    let mut legs = [RoundedLeg::default(); 8];
    // (Warm-up: one evaluation of each kind before counting.)
    let _ = Circle::new(v(0.0, 0.0), 30.0, 0.0, true).unwrap().point_at(1.0);
    let (allocations, sum) = allocations_during(|| {
        let spline = Spline::new(&points, CatmullRom::Centripetal, &mut splines).unwrap();
        let rounded = RoundedWaypoints::new(&corners, 8.0, &mut legs).unwrap();
        let owned = OwnedPath::new(PathSpec::Spline { points_m: &points, kind: CatmullRom::Uniform }).unwrap();
        let paths = [
            owned.path(),
            AnyPath::Spline(spline),
            AnyPath::Rounded(rounded),
            AnyPath::Circle(Circle::new(v(0.0, 0.0), 30.0, 0.0, true).unwrap()),
            AnyPath::Arc(Arc::new(v(0.0, 0.0), 30.0, 0.0, 3.0, true).unwrap()),
            AnyPath::Segment(Segment::new(v(0.0, 0.0), v(10.0, 3.0)).unwrap()),
        ];
        let mut sum = 0.0;
        for path in paths {
            let reference = PathReference::new(path, 1.0, 0.0, 0.0).unwrap();
            let mut hint = 0.0;
            for k in 0..1000 {
                let r = reference.reference_at(k as f64 * 0.1);
                let projection = path.nearest(&(r.point.position_m + r.point.normal()), hint, 5.0);
                hint = projection.point.s_m;
                sum += r.acceleration_m_s2.x + projection.cross_track_m + path.min_radius_m().min(1e3);
            }
        }
        sum
    });
    assert!(sum.is_finite());
    assert_eq!(allocations, 0);
}

// ---------------------------------------------------------------------------------------------
// Owned paths

/// Every kind, as a spec, with the borrowed path built here by its own constructor.
fn check_owned_matches_borrowed(spec: PathSpec<'_, f64>, borrowed: AnyPath<'_, f64>) {
    let owned = OwnedPath::new(spec).unwrap();
    assert_eq!(owned.spec(), spec);
    assert_eq!(owned.length_m(), borrowed.length_m());
    assert_eq!(owned.piece_count(), borrowed.piece_count());
    for i in 0..borrowed.piece_count() {
        assert_eq!(owned.piece(i), borrowed.piece(i));
    }
    for k in -10..=210 {
        let s = borrowed.length_m() * k as f64 / 200.0;
        assert_eq!(owned.point_at(s), borrowed.point_at(s), "{spec:?} at {s}");
        let h = v(3.0, -2.0) + borrowed.point_at(s).position_m;
        assert_eq!(owned.nearest(&h, s, 4.0), borrowed.nearest(&h, s, 4.0));
    }
}

#[test]
fn an_owned_path_is_the_borrowed_one() {
    let corners = corner_points();
    let points = spline_points();
    let mut legs = [RoundedLeg::default(); 8];
    let mut pieces = [SplinePiece::default(); 8];
    check_owned_matches_borrowed(
        PathSpec::Rounded { points_m: &corners, turn_radius_m: 8.0 },
        AnyPath::Rounded(RoundedWaypoints::new(&corners, 8.0, &mut legs).unwrap()),
    );
    check_owned_matches_borrowed(
        PathSpec::Spline { points_m: &points, kind: CatmullRom::Chordal },
        AnyPath::Spline(Spline::new(&points, CatmullRom::Chordal, &mut pieces).unwrap()),
    );
    let (c, r) = (v(4.0, 5.0), 30.0);
    check_owned_matches_borrowed(
        PathSpec::Circle { centre_m: c, radius_m: r, start_angle_rad: 0.3, clockwise: false },
        AnyPath::Circle(Circle::new(c, r, 0.3, false).unwrap()),
    );
    check_owned_matches_borrowed(
        PathSpec::Arc { centre_m: c, radius_m: r, start_angle_rad: 0.3, sweep_rad: 1.0, clockwise: true },
        AnyPath::Arc(Arc::new(c, r, 0.3, 1.0, true).unwrap()),
    );
    check_owned_matches_borrowed(
        PathSpec::Segment { start_m: c, end_m: v(40.0, 9.0) },
        AnyPath::Segment(Segment::new(c, v(40.0, 9.0)).unwrap()),
    );
    // Too many points, and what the constructors refuse, are refused.
    let many: Vec<Vector2<f64>> = (0..=MAX_PATH_POINTS).map(|i| v(i as f64, (i % 2) as f64)).collect();
    assert!(matches!(
        OwnedPath::new(PathSpec::Spline { points_m: &many, kind: CatmullRom::Centripetal }),
        Err(Error::InvalidParameter { name: "number of path points", .. })
    ));
    assert!(OwnedPath::new(PathSpec::Spline { points_m: &many[..MAX_PATH_POINTS], kind: CatmullRom::Centripetal }).is_ok());
    assert!(matches!(
        OwnedPath::new(PathSpec::Rounded { points_m: &corners, turn_radius_m: 15.0 }),
        Err(Error::InvalidWaypoint { index: 3, .. })
    ));
}

#[cfg(feature = "serde")]
#[test]
fn an_owned_path_is_saved_as_its_spec_and_restored_checked() {
    let corners = corner_points();
    let points = spline_points();
    let specs = [
        PathSpec::Rounded { points_m: &corners, turn_radius_m: 8.0 },
        PathSpec::Spline { points_m: &points, kind: CatmullRom::Centripetal },
        PathSpec::Circle { centre_m: v(1.0, 2.0), radius_m: 30.0, start_angle_rad: 0.1, clockwise: true },
        PathSpec::Arc { centre_m: v(1.0, 2.0), radius_m: 30.0, start_angle_rad: 0.1, sweep_rad: 2.0, clockwise: false },
        PathSpec::Segment { start_m: v(1.0, 2.0), end_m: v(0.1, 0.7) },
    ];
    for spec in specs {
        let owned = OwnedPath::new(spec).unwrap();
        let text = serde_json::to_string(&owned).unwrap();
        let back: OwnedPath<f64> = serde_json::from_str(&text).unwrap();
        assert_eq!(back, owned, "{text}");
    }
    // A saved radius that does not fit is refused when read, naming the corner.
    let text = serde_json::to_string(&OwnedPath::new(specs[0]).unwrap()).unwrap().replace("\"turn_radius_m\":8.0", "\"turn_radius_m\":15.0");
    let err = serde_json::from_str::<OwnedPath<f64>>(&text).unwrap_err().to_string();
    assert!(err.contains("turn radius") && err.contains("index 3"), "{err}");
}

#[test]
fn leg_at_counts_the_turn_onto_a_leg_with_that_leg() {
    // A lawnmower of 90 deg corners, radius 10 m: each arc starts R tan(45 deg) = R before its
    // waypoint, so leg i (i >= 1) begins at the sum of the legs before it, less R at each
    // corner passed (R + R of the tangent lengths, plus the arc R pi / 2 for each earlier
    // corner), and a spline's piece i spans point i to point i + 1.
    let points = [Vector2::new(0.0, 0.0), Vector2::new(200.0, 0.0), Vector2::new(200.0, 40.0), Vector2::new(0.0, 40.0)];
    let radius = 10.0;
    let mut table = [RoundedLeg::default(); 4];
    let path = RoundedWaypoints::new(&points, radius, &mut table).unwrap();
    let corner = radius * std::f64::consts::FRAC_PI_2; // one arc's length
    let starts = [f64::NEG_INFINITY, 200.0 - radius, 200.0 - radius + corner + (40.0 - 2.0 * radius)];
    for (leg, &start) in starts.iter().enumerate().skip(1) {
        assert_eq!(path.leg_at(start - 1e-6), leg - 1, "just before the turn onto leg {leg}");
        assert_eq!(path.leg_at(start + 1e-6), leg, "just after the start of the turn onto leg {leg}");
    }
    assert_eq!(path.leg_at(-50.0), 0);
    assert_eq!(path.leg_at(1e6), 2);
    let mut pieces = [SplinePiece::default(); 3];
    let spline = Spline::new(&points, CatmullRom::Centripetal, &mut pieces).unwrap();
    // Each point is on the spline at its piece's boundary: the projection of point 2 is where
    // piece 1 ends and piece 2 begins.
    let at = spline.nearest(&points[2], spline.length_m() * 0.6, spline.length_m()).point.s_m;
    assert_eq!(spline.leg_at(at - 1e-6), 1);
    assert_eq!(spline.leg_at(at + 1e-6), 2);
    assert_eq!(spline.leg_at(-1.0), 0);
    assert_eq!(spline.leg_at(1e6), 2);
}
