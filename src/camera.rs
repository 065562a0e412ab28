//! Cameras and projections, with the conventions of DESIGN.md §3.
//!
//! - View space is right-handed: camera at the origin looking down -Z, +Y up, +X right.
//!   View depth is `-z_view`, positive in front of the camera.
//! - Image row 0 is the top of the picture; pixel (x, y) has its centre at
//!   `u = (x + 0.5) / W`, `v = (y + 0.5) / H`.
//! - Clip space is Vulkan's: depth in 0..1 and framebuffer y pointing down, so the projection
//!   matrices here flip y (view +Y lands on row 0).
//!
//! ## Large worlds: camera-relative coordinates
//!
//! Everything the GPU and the ray caster see is f32. f32 world coordinates have a spacing of
//! `|x| * 2^-23`: 0.008 units at 1e5 and a whole unit at 1e7, so a scene flattened to world
//! space in f32 that far from the origin has lost its shape before the first pixel is drawn,
//! and a view matrix whose translation column holds -1e7 cancels it away in f32 arithmetic.
//! The remedy is to pick an origin near the camera, do every large subtraction in f64 and
//! hand the GPU coordinates relative to it:
//!
//! ```
//! use glam::DVec3;
//! use layered_ao::camera::{Projection, WorldCamera};
//! use layered_ao::scene::builtin::builtin;
//! let b = builtin("cornell").unwrap();
//! let far = DVec3::splat(1e7);
//! let world = WorldCamera::look_at(far + DVec3::new(0.0, 2.0, 6.2), far, DVec3::Y, b.camera.projection);
//! let origin = world.eye; // the recommended origin: the eye itself
//! let camera = world.relative_to(origin); // f32 camera in origin-relative coordinates
//! let mesh = b.scene.flatten_relative(origin); // geometry in the same coordinates
//! # let _ = (camera, mesh);
//! ```
//!
//! With the eye as origin, the relative view matrix is a pure rotation and every relative
//! coordinate is small where precision matters (near the camera), so the result is that of the
//! same scene and camera at the world origin: `tests/stability.rs` finds it bit-identical at
//! offsets of 1e5 and 1e7, where the naive f32 path puts half the pixels' depth off by more
//! than 1%. Everything that
//! meets in one computation must use the same origin: the mesh, the camera, the reference. For
//! temporal filtering keep one origin for consecutive frames (both cameras relative to it) and
//! move it only together with a history reset, or when the camera has moved far enough that
//! the relative coordinates grow large.

use glam::{DMat4, DVec3, DVec4, Mat4, Vec3, Vec4};

/// How perspective depth is mapped into the 0..1 depth range.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum DepthMode {
    /// near -> 0, far -> 1.
    Standard,
    /// near -> 1, far -> 0 (better float precision far away).
    Reversed,
    /// near -> 1, infinitely far -> 0; the far distance is ignored.
    ReversedInfinite,
}

/// A projection. Distances are in world units, angles in radians.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Projection {
    Perspective {
        fov_y_rad: f32,
        near: f32,
        /// Ignored for [`DepthMode::ReversedInfinite`].
        far: f32,
        depth: DepthMode,
    },
    /// Standard depth (near -> 0, far -> 1); `height` is the visible view-space height.
    Orthographic { height: f32, near: f32, far: f32 },
}

/// A ray in view or world space; `dir` is unit length.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    pub origin: Vec3,
    pub dir: Vec3,
}

/// A camera: where it is, where it looks, and how it projects.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// World-from-view is the inverse of this.
    pub view_from_world: Mat4,
    pub projection: Projection,
}

impl Camera {
    /// A camera at `eye` looking at `target`; `up` picks the roll (it need not be orthogonal to
    /// the view direction, only not parallel to it).
    pub fn look_at(eye: Vec3, target: Vec3, up: Vec3, projection: Projection) -> Self {
        Self {
            view_from_world: look_at(eye, target, up),
            projection,
        }
    }

    /// The camera position in world space.
    pub fn eye(&self) -> Vec3 {
        self.view_from_world.inverse().w_axis.truncate()
    }

    /// Vulkan clip-from-view matrix for an image of the given aspect ratio (width / height):
    /// depth 0..1 as the [`DepthMode`] says, and view +Y on framebuffer row 0 (clip y flipped).
    ///
    /// With view depth `d = -z_view`, perspective depth is `A z + B` over `w = d`:
    /// standard `A = f/(n-f)`, `B = n f/(n-f)` (n -> 0, f -> 1); reversed swaps n and f;
    /// reversed-infinite is the limit f -> inf of reversed: `A = 0`, `B = n`, so depth = n/d.
    /// The camera of an image `height_px` high widened by `guard_px` pixels on every side, for
    /// a G-buffer of `(width + 2 guard_px) x (height + 2 guard_px)`: its pixel `(x + guard_px,
    /// y + guard_px)` has the ray of this camera's pixel `(x, y)` (the frustum's half extents
    /// grow by the ratio of the sizes, the aspect follows the G-buffer's; up to rounding, the
    /// same rays).
    pub fn with_guard_band(&self, guard_px: u32, height_px: u32) -> Camera {
        let height = height_px;
        if guard_px == 0 || height == 0 {
            return *self;
        }
        let scale = (height + 2 * guard_px) as f64 / height as f64;
        let projection = match self.projection {
            Projection::Perspective {
                fov_y_rad,
                near,
                far,
                depth,
            } => Projection::Perspective {
                fov_y_rad: (2.0 * ((0.5 * fov_y_rad as f64).tan() * scale).atan()) as f32,
                near,
                far,
                depth,
            },
            Projection::Orthographic { height: h, near, far } => Projection::Orthographic {
                height: (h as f64 * scale) as f32,
                near,
                far,
            },
        };
        Camera { projection, ..*self }
    }

    pub fn clip_from_view(&self, aspect: f32) -> Mat4 {
        match self.projection {
            Projection::Perspective {
                fov_y_rad,
                near,
                far,
                depth,
            } => {
                let sy = 1.0 / (0.5 * fov_y_rad).tan();
                let sx = sy / aspect;
                let (a, b) = match depth {
                    DepthMode::Standard => (far / (near - far), near * far / (near - far)),
                    DepthMode::Reversed => (near / (far - near), near * far / (far - near)),
                    DepthMode::ReversedInfinite => (0.0, near),
                };
                Mat4::from_cols(
                    Vec4::new(sx, 0.0, 0.0, 0.0),
                    Vec4::new(0.0, -sy, 0.0, 0.0),
                    Vec4::new(0.0, 0.0, a, -1.0),
                    Vec4::new(0.0, 0.0, b, 0.0),
                )
            }
            Projection::Orthographic { height, near, far } => {
                let sy = 2.0 / height;
                let sx = sy / aspect;
                // depth = (d - n) / (f - n) with d = -z.
                let a = -1.0 / (far - near);
                let b = -near / (far - near);
                Mat4::from_cols(
                    Vec4::new(sx, 0.0, 0.0, 0.0),
                    Vec4::new(0.0, -sy, 0.0, 0.0),
                    Vec4::new(0.0, 0.0, a, 0.0),
                    Vec4::new(0.0, 0.0, b, 1.0),
                )
            }
        }
    }

    /// The primary ray through the centre of pixel (x, y) of a `width` x `height` image, in view
    /// space, exactly as DESIGN.md §3 states it.
    pub fn primary_ray_view(&self, x: u32, y: u32, width: u32, height: u32) -> Ray {
        let u = (x as f32 + 0.5) / width as f32;
        let v = (y as f32 + 0.5) / height as f32;
        let aspect = width as f32 / height as f32;
        match self.projection {
            Projection::Perspective { fov_y_rad, .. } => {
                let t = (0.5 * fov_y_rad).tan();
                let dir = Vec3::new((2.0 * u - 1.0) * aspect * t, (1.0 - 2.0 * v) * t, -1.0);
                Ray {
                    origin: Vec3::ZERO,
                    dir: dir.normalize(),
                }
            }
            Projection::Orthographic { height: h, .. } => Ray {
                origin: Vec3::new((2.0 * u - 1.0) * aspect * 0.5 * h, (1.0 - 2.0 * v) * 0.5 * h, 0.0),
                dir: Vec3::NEG_Z,
            },
        }
    }

    /// The same primary ray in world space. The direction is renormalised: the view matrix is
    /// a rigid transform, so this only removes rounding.
    pub fn primary_ray_world(&self, x: u32, y: u32, width: u32, height: u32) -> Ray {
        let r = self.primary_ray_view(x, y, width, height);
        let world_from_view = self.view_from_world.inverse();
        Ray {
            origin: world_from_view.transform_point3(r.origin),
            dir: world_from_view.transform_vector3(r.dir).normalize(),
        }
    }

    /// Near plane distance, in world units.
    pub fn near(&self) -> f32 {
        match self.projection {
            Projection::Perspective { near, .. } | Projection::Orthographic { near, .. } => near,
        }
    }

    /// Far plane distance in world units; `f32::INFINITY` for a reversed-infinite projection.
    pub fn far(&self) -> f32 {
        match self.projection {
            Projection::Perspective {
                depth: DepthMode::ReversedInfinite,
                ..
            } => f32::INFINITY,
            Projection::Perspective { far, .. } | Projection::Orthographic { far, .. } => far,
        }
    }
}

/// A camera placed in f64 world coordinates (see "Large worlds" in the module docs). It is
/// never given to the GPU itself: [`WorldCamera::relative_to`] turns it into the f32 [`Camera`]
/// of the same view in coordinates relative to an origin.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WorldCamera {
    /// Eye position, world units.
    pub eye: DVec3,
    /// The point looked at, world units.
    pub target: DVec3,
    /// Picks the roll; not parallel to `target - eye`.
    pub up: DVec3,
    pub projection: Projection,
}

impl WorldCamera {
    /// The f64 counterpart of [`Camera::look_at`].
    pub fn look_at(eye: DVec3, target: DVec3, up: DVec3, projection: Projection) -> Self {
        Self {
            eye,
            target,
            up,
            projection,
        }
    }

    /// View-from-world in f64, for world coordinates.
    pub fn view_from_world(&self) -> DMat4 {
        look_at_f64(self.eye, self.target, self.up)
    }

    /// The same camera in coordinates relative to `origin` (a world point `p` has relative
    /// coordinates `p - origin`): its rotation comes from `target - eye` in f64 and its
    /// translation is `-R (eye - origin)`, also in f64, so nothing large is ever rounded to
    /// f32. With `origin = eye` (the recommended use) the translation is exactly zero.
    pub fn relative_to(&self, origin: DVec3) -> Camera {
        Camera {
            view_from_world: look_at_f64(self.eye - origin, self.target - origin, self.up).as_mat4(),
            projection: self.projection,
        }
    }
}

/// [`look_at`] in f64. Shared by [`WorldCamera`]; written out rather than taken from glam so
/// that it is the same formula as the f32 version, operation for operation.
fn look_at_f64(eye: DVec3, target: DVec3, up: DVec3) -> DMat4 {
    let f = (target - eye).normalize();
    let s = f.cross(up).normalize();
    let u = s.cross(f);
    DMat4::from_cols(
        DVec4::new(s.x, u.x, -f.x, 0.0),
        DVec4::new(s.y, u.y, -f.y, 0.0),
        DVec4::new(s.z, u.z, -f.z, 0.0),
        DVec4::new(-s.dot(eye), -u.dot(eye), f.dot(eye), 1.0),
    )
}

/// Right-handed view matrix: the camera at `eye` looks down -Z towards `target`, +Y as close
/// to `up` as the view direction allows.
pub fn look_at(eye: Vec3, target: Vec3, up: Vec3) -> Mat4 {
    let f = (target - eye).normalize();
    let s = f.cross(up).normalize();
    let u = s.cross(f);
    Mat4::from_cols(
        Vec4::new(s.x, u.x, -f.x, 0.0),
        Vec4::new(s.y, u.y, -f.y, 0.0),
        Vec4::new(s.z, u.z, -f.z, 0.0),
        Vec4::new(-s.dot(eye), -u.dot(eye), f.dot(eye), 1.0),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn persp(depth: DepthMode) -> Camera {
        Camera::look_at(
            Vec3::new(0.0, 0.0, 5.0),
            Vec3::ZERO,
            Vec3::Y,
            Projection::Perspective {
                fov_y_rad: 60f32.to_radians(),
                near: 0.1,
                far: 100.0,
                depth,
            },
        )
    }

    #[test]
    fn depth_modes_map_near_and_far_as_documented() {
        for (mode, near_ndc, far_ndc) in [
            (DepthMode::Standard, 0.0, 1.0),
            (DepthMode::Reversed, 1.0, 0.0),
            (DepthMode::ReversedInfinite, 1.0, 0.001),
        ] {
            let p = persp(mode).clip_from_view(1.5);
            let at = |d: f32| {
                let c = p * Vec4::new(0.0, 0.0, -d, 1.0);
                c.z / c.w
            };
            assert!((at(0.1) - near_ndc).abs() < 1e-5, "{mode:?} near");
            // For the infinite projection depth at 100 is near/100 = 0.001.
            assert!((at(100.0) - far_ndc).abs() < 1e-5, "{mode:?} far");
        }
    }

    #[test]
    fn look_at_puts_the_target_straight_ahead() {
        let eye = Vec3::new(1.0, 2.0, 3.0);
        let v = look_at(eye, Vec3::new(4.0, 0.0, -1.0), Vec3::Y);
        let t = v.transform_point3(Vec3::new(4.0, 0.0, -1.0));
        assert!(t.x.abs() < 1e-5 && t.y.abs() < 1e-5 && t.z < 0.0);
        assert!(v.transform_point3(eye).length() < 1e-5);
        // Up stays up.
        assert!(v.transform_vector3(Vec3::Y).y > 0.0);
    }

    #[test]
    fn world_camera_relative_to_its_eye_is_a_rotation_of_the_same_view() {
        let projection = persp(DepthMode::Standard).projection;
        let (eye, target) = (Vec3::new(1.0, 2.0, 3.0), Vec3::new(4.0, 0.0, -1.0));
        let plain = Camera::look_at(eye, target, Vec3::Y, projection);
        for offset in [0.0, 1e5, 1e7, 1e12] {
            let o = DVec3::splat(offset);
            let world = WorldCamera::look_at(eye.as_dvec3() + o, target.as_dvec3() + o, DVec3::Y, projection);
            let rel = world.relative_to(world.eye);
            // Zero translation, and the rotation of the untranslated camera to f32 rounding
            // (the f64 formula rounds once, the f32 one at every step: a few ulps apart).
            assert_eq!(rel.view_from_world.w_axis, Vec4::W, "offset {offset}");
            let d = (rel.view_from_world - plain.view_from_world.mul_mat4(&Mat4::from_translation(eye)))
                .to_cols_array()
                .iter()
                .fold(0f32, |m, v| m.max(v.abs()));
            assert!(d < 1e-6, "offset {offset}: rotation differs by {d}");
            // The offset cancels exactly in f64 for these values: every offset gives the same
            // relative camera, bit for bit.
            let at_zero = WorldCamera::look_at(eye.as_dvec3(), target.as_dvec3(), DVec3::Y, projection);
            assert_eq!(rel, at_zero.relative_to(at_zero.eye), "offset {offset}");
        }
    }

    #[test]
    fn view_up_lands_on_row_zero() {
        let cam = persp(DepthMode::Standard);
        let p = cam.clip_from_view(1.0);
        let c = p * Vec4::new(0.0, 1.0, -5.0, 1.0);
        // Vulkan NDC y = -1 is the top row of the framebuffer.
        assert!(c.y / c.w < 0.0);
        // And the primary ray of row 0 points up.
        assert!(cam.primary_ray_view(0, 0, 8, 8).dir.y > 0.0);
    }

    #[test]
    fn primary_ray_projects_back_onto_its_pixel_centre() {
        let cam = persp(DepthMode::Reversed);
        let (w, h) = (37u32, 23u32);
        let p = cam.clip_from_view(w as f32 / h as f32);
        for (x, y) in [(0, 0), (36, 22), (18, 11), (5, 17)] {
            let r = cam.primary_ray_view(x, y, w, h);
            let c = p * (r.origin + 3.0 * r.dir).extend(1.0);
            let px = (c.x / c.w * 0.5 + 0.5) * w as f32;
            let py = (c.y / c.w * 0.5 + 0.5) * h as f32;
            assert!((px - (x as f32 + 0.5)).abs() < 1e-3 && (py - (y as f32 + 0.5)).abs() < 1e-3);
        }
    }
}
