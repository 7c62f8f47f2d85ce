//! Affine transforms in f64: an object's `world_from_object`, and the matrices derived from it.
//!
//! Scene files give scale, rotate and translate; they are applied in that order to object
//! points: `p_world = T * R * S * p_object`. Normals go through the inverse transpose
//! (`n_world = (M^-1)^T n_object`), so they stay perpendicular to surfaces under non-uniform
//! scale.

use glam::{DMat3, DMat4, DVec3};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transform {
    /// world_from_object
    pub m: DMat4,
    /// object_from_world
    pub inv: DMat4,
    /// (M^-1)^T of the linear part: transforms normals.
    pub normal_m: DMat3,
}

impl Transform {
    pub const IDENTITY: Transform = Transform {
        m: DMat4::IDENTITY,
        inv: DMat4::IDENTITY,
        normal_m: DMat3::IDENTITY,
    };

    /// `T * R * S`. `axis` need not be unit length but must not be zero, and every scale
    /// factor must be non-zero: the caller validates both.
    pub fn from_srt(scale: DVec3, axis: DVec3, angle_deg: f64, translate: DVec3) -> Transform {
        let r = if angle_deg == 0.0 {
            DMat4::IDENTITY
        } else {
            DMat4::from_axis_angle(axis.normalize(), angle_deg.to_radians())
        };
        let m = DMat4::from_translation(translate) * r * DMat4::from_scale(scale);
        Transform::from_matrix(m)
    }

    pub fn from_matrix(m: DMat4) -> Transform {
        let inv = m.inverse();
        let normal_m = DMat3::from_mat4(inv).transpose();
        Transform { m, inv, normal_m }
    }

    pub fn point(&self, p: DVec3) -> DVec3 {
        self.m.transform_point3(p)
    }

    pub fn vector(&self, v: DVec3) -> DVec3 {
        self.m.transform_vector3(v)
    }

    /// The transformed normal, not normalised.
    pub fn normal(&self, n: DVec3) -> DVec3 {
        self.normal_m * n
    }

    pub fn inv_point(&self, p: DVec3) -> DVec3 {
        self.inv.transform_point3(p)
    }

    pub fn inv_vector(&self, v: DVec3) -> DVec3 {
        self.inv.transform_vector3(v)
    }

    /// True when the transform mirrors (negative determinant): triangle winding flips.
    pub fn swaps_handedness(&self) -> bool {
        self.m.determinant() < 0.0
    }

    pub fn then(&self, outer: &Transform) -> Transform {
        Transform::from_matrix(outer.m * self.m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// f64 rounding of a few matrix products on unit-sized values.
    const TOL: f64 = 1e-12;

    #[test]
    fn order_is_scale_then_rotate_then_translate() {
        let t = Transform::from_srt(
            DVec3::new(2.0, 1.0, 1.0),
            DVec3::Z,
            90.0,
            DVec3::new(0.0, 0.0, 5.0),
        );
        // (1,0,0) -> scale (2,0,0) -> rotate 90 deg about z (0,2,0) -> translate (0,2,5)
        assert!((t.point(DVec3::X) - DVec3::new(0.0, 2.0, 5.0)).length() < TOL);
    }

    #[test]
    fn normals_use_inverse_transpose_under_nonuniform_scale() {
        let t = Transform::from_srt(DVec3::new(1.0, 4.0, 1.0), DVec3::Y, 0.0, DVec3::ZERO);
        // The plane x + y = 1 has normal (1,1,0); scaled by 4 in y it becomes x + y/4 = 1,
        // whose normal is (1, 1/4, 0).
        let n = t.normal(DVec3::new(1.0, 1.0, 0.0));
        assert!((n.normalize() - DVec3::new(1.0, 0.25, 0.0).normalize()).length() < TOL);
        // A tangent of the scaled plane stays perpendicular to the transformed normal.
        let tangent = t.vector(DVec3::new(1.0, -1.0, 0.0));
        assert!(n.dot(tangent).abs() < TOL);
    }
}
