//! Camera rays at chosen pixels equal directions worked out by hand.

use glam::DVec3;
use refshade::scene::camera::{Camera, Projection};

/// f64 rounding of a handful of operations on unit-sized values.
const TOL: f64 = 1e-12;

fn close(a: DVec3, b: DVec3) -> bool {
    (a - b).length() < TOL
}

#[test]
fn perspective_rays_through_pixel_centres_and_corners() {
    // Eye at the origin looking down -z, fov 90 degrees: tan(45) = 1, so the image plane at
    // distance 1 spans [-aspect, aspect] x [-1, 1]. 4 x 2 pixels, aspect 2.
    let c = Camera::new(
        Projection::Perspective,
        DVec3::ZERO,
        DVec3::new(0.0, 0.0, -1.0),
        DVec3::Y,
        90.0,
        1.0,
        4,
        2,
    )
    .unwrap();
    // Pixel (0, 0) centre = raster (0.5, 0.5): ndc (-0.75, 0.5) -> (-1.5, 0.5, -1).
    assert!(close(c.ray(0.5, 0.5).dir, DVec3::new(-1.5, 0.5, -1.0)));
    // Pixel (3, 1) centre: ndc (0.75, -0.5) -> (1.5, -0.5, -1).
    assert!(close(c.ray(3.5, 1.5).dir, DVec3::new(1.5, -0.5, -1.0)));
    // The image centre (raster (2, 1)) is the view direction; the top-left corner (0, 0) is
    // (-2, 1, -1): row 0 at the top, column 0 on the left.
    assert!(close(c.ray(2.0, 1.0).dir, DVec3::new(0.0, 0.0, -1.0)));
    assert!(close(c.ray(0.0, 0.0).dir, DVec3::new(-2.0, 1.0, -1.0)));
    assert_eq!(c.ray(0.5, 0.5).origin, DVec3::ZERO);
}

#[test]
fn perspective_look_at_a_rotated_view() {
    // Eye at (5, 0, 0) looking at the origin with up +y: -w = -x, u = up x w = y x x = -z.
    // fov 60: tan(30) = 1/sqrt(3). 1 x 1 image: the pixel centre is the view direction, the
    // top-right corner (1, 0) is -x + (1/sqrt 3)(u + v) = (-1, 1/sqrt3, -1/sqrt3).
    let c = Camera::new(
        Projection::Perspective,
        DVec3::new(5.0, 0.0, 0.0),
        DVec3::ZERO,
        DVec3::Y,
        60.0,
        1.0,
        1,
        1,
    )
    .unwrap();
    let k = 1.0 / 3f64.sqrt();
    assert!(close(c.ray(0.5, 0.5).dir, DVec3::new(-1.0, 0.0, 0.0)));
    assert!(close(c.ray(1.0, 0.0).dir, DVec3::new(-1.0, k, -k)));
    assert!(close(c.u, DVec3::new(0.0, 0.0, -1.0)));
}

#[test]
fn orthographic_rays_are_parallel_and_offset_by_view_height() {
    // view_height 4 over 2 rows: each pixel is 2 world units; 2 x 2 image, aspect 1.
    let c = Camera::new(
        Projection::Orthographic,
        DVec3::new(0.0, 0.0, 10.0),
        DVec3::ZERO,
        DVec3::Y,
        40.0,
        4.0,
        2,
        2,
    )
    .unwrap();
    let r = c.ray(0.5, 0.5);
    assert!(close(r.origin, DVec3::new(-1.0, 1.0, 10.0)));
    assert!(close(r.dir, DVec3::new(0.0, 0.0, -1.0)));
    let r = c.ray(1.5, 1.5);
    assert!(close(r.origin, DVec3::new(1.0, -1.0, 10.0)));
    assert!(close(r.dir, DVec3::new(0.0, 0.0, -1.0)));
}

#[test]
fn degenerate_cameras_are_rejected() {
    let make = |eye: DVec3, target: DVec3, up: DVec3, fov: f64| {
        Camera::new(Projection::Perspective, eye, target, up, fov, 1.0, 8, 8)
    };
    assert_eq!(
        make(DVec3::ONE, DVec3::ONE, DVec3::Y, 40.0).unwrap_err().0,
        "target"
    );
    assert_eq!(
        make(DVec3::ZERO, DVec3::Y, DVec3::Y, 40.0).unwrap_err().0,
        "up"
    );
    assert_eq!(
        make(DVec3::ZERO, DVec3::X, DVec3::ZERO, 40.0)
            .unwrap_err()
            .0,
        "up"
    );
    assert_eq!(
        make(DVec3::ZERO, DVec3::X, DVec3::Y, 180.0).unwrap_err().0,
        "fov_y_deg"
    );
    assert_eq!(
        make(DVec3::ZERO, DVec3::X, DVec3::Y, 0.0).unwrap_err().0,
        "fov_y_deg"
    );
}
