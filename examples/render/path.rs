//! The camera path of a multi-frame run (`--frames N --path orbit|dolly`): frame 0 is the
//! scene's camera exactly, the last frame is at the full amount, and the frames between are
//! spaced evenly.
//!
//! Both paths move the scene's camera rigidly (the view matrix times a world-space motion), so
//! its roll and projection are kept and nothing is re-derived from an up vector.

use crate::cli::CameraPath;
use glam::{Mat4, Vec3};
use layered_ao::camera::Camera;

/// The cameras of one run.
#[derive(Clone, Copy, Debug)]
pub struct CameraTrack {
    pub base: Camera,
    /// What the camera looks at: the orbit's centre, the dolly's goal.
    pub target: Vec3,
    /// Unit axis of the orbit.
    pub vertical: Vec3,
    pub path: CameraPath,
    pub frames: u32,
}

impl CameraTrack {
    /// How far along the path `frame` is: 0 for the first frame, 1 for the last.
    pub fn progress(&self, frame: u32) -> f32 {
        if self.frames <= 1 {
            0.0
        } else {
            frame.min(self.frames - 1) as f32 / (self.frames - 1) as f32
        }
    }

    /// The camera of `frame` (0-based).
    pub fn camera(&self, frame: u32) -> Camera {
        let t = self.progress(frame);
        if t == 0.0 {
            // Exactly the scene's camera, not a product with an identity that rounds.
            return self.base;
        }
        // The motion of the camera in world space; the view matrix takes its inverse.
        let world_motion_inverse = match self.path {
            CameraPath::Orbit { total_deg } => {
                let angle_rad = (total_deg * t).to_radians();
                // Rotating the world by -angle about the axis through the target is the same as
                // rotating the camera by +angle about it.
                Mat4::from_translation(self.target)
                    * Mat4::from_axis_angle(self.vertical, -angle_rad)
                    * Mat4::from_translation(-self.target)
            }
            CameraPath::Dolly { fraction } => {
                let step = (self.target - self.base.eye()) * (fraction * t);
                Mat4::from_translation(-step)
            }
        };
        Camera {
            view_from_world: self.base.view_from_world * world_motion_inverse,
            projection: self.base.projection,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cli::CameraArgs;

    fn track(path: CameraPath, frames: u32) -> CameraTrack {
        let setup = crate::setup::load("cornell", &CameraArgs::default(), 4.0 / 3.0).unwrap();
        CameraTrack {
            base: setup.camera,
            target: setup.target,
            vertical: setup.vertical,
            path,
            frames,
        }
    }

    fn distance(camera: &Camera, target: Vec3) -> f32 {
        (camera.eye() - target).length()
    }

    /// Where the target lands in the camera's view (x, y near 0: on the view axis).
    fn target_in_view(camera: &Camera, target: Vec3) -> Vec3 {
        camera.view_from_world.transform_point3(target)
    }

    #[test]
    fn frame_zero_is_the_scene_camera() {
        for path in [
            CameraPath::Orbit { total_deg: 10.0 },
            CameraPath::Dolly { fraction: 0.1 },
        ] {
            let t = track(path, 16);
            assert_eq!(t.camera(0), t.base, "{path:?}");
            assert_ne!(t.camera(1), t.base, "{path:?}: frame 1 moves");
        }
    }

    #[test]
    fn orbit_keeps_the_eye_target_distance_and_turns_the_full_angle() {
        let t = track(CameraPath::Orbit { total_deg: 10.0 }, 16);
        let d0 = distance(&t.base, t.target);
        for frame in 0..16 {
            let c = t.camera(frame);
            let d = distance(&c, t.target);
            assert!((d - d0).abs() <= 1e-5 * d0, "frame {frame}: {d} vs {d0}");
            // Still looking at the target.
            let v = target_in_view(&c, t.target);
            assert!(
                v.x.abs() <= 1e-4 * d0 && v.y.abs() <= 1e-4 * d0,
                "frame {frame}: {v}"
            );
            // The height above the target does not change in an orbit about the vertical.
            let h = (c.eye() - t.target).dot(t.vertical);
            let h0 = (t.base.eye() - t.target).dot(t.vertical);
            assert!((h - h0).abs() <= 1e-5 * d0, "frame {frame}: height {h} vs {h0}");
        }
        // The last frame is 10 degrees round, counter-clockwise seen from above (+Y).
        let flat = |v: Vec3| (v - t.vertical * v.dot(t.vertical)).normalize();
        let a = flat(t.base.eye() - t.target);
        let b = flat(t.camera(15).eye() - t.target);
        let angle_deg = a.cross(b).dot(t.vertical).atan2(a.dot(b)).to_degrees();
        assert!((angle_deg - 10.0).abs() < 1e-3, "{angle_deg}");
        // Evenly spaced: frame 5 of 16 is a third of the way.
        let c = flat(t.camera(5).eye() - t.target);
        let third_deg = a.cross(c).dot(t.vertical).atan2(a.dot(c)).to_degrees();
        assert!((third_deg - 10.0 / 3.0).abs() < 1e-3, "{third_deg}");
    }

    #[test]
    fn dolly_shortens_the_distance_by_the_fraction() {
        let t = track(CameraPath::Dolly { fraction: 0.1 }, 16);
        let d0 = distance(&t.base, t.target);
        let last = t.camera(15);
        let d = distance(&last, t.target);
        assert!((d - 0.9 * d0).abs() <= 1e-5 * d0, "{d} vs {}", 0.9 * d0);
        let half = distance(&t.camera(5), t.target);
        assert!((half - (1.0 - 0.1 / 3.0) * d0).abs() <= 1e-5 * d0, "{half}");
        // Straight towards the target: it stays on the view axis.
        let v = target_in_view(&last, t.target);
        assert!(v.x.abs() <= 1e-4 * d0 && v.y.abs() <= 1e-4 * d0, "{v}");
        assert!((-v.z - d).abs() <= 1e-4 * d0);
    }

    #[test]
    fn a_single_frame_never_moves() {
        let t = track(CameraPath::Orbit { total_deg: 90.0 }, 1);
        assert_eq!(t.progress(0), 0.0);
        assert_eq!(t.camera(0), t.base);
    }
}
