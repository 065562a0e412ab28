//! The per-pixel estimator of k_A: primary hit, camera-facing normal, offset origin,
//! N hemisphere rays, fraction unoccluded.

use super::sampling::{direction, hammersley, pixel_rotation, Frame};
use super::ReferenceSettings;
use crate::camera::{Camera, Projection};
use crate::raycast::{Hit, NearField, RayCaster};
use glam::Vec3;

/// The visible surface of one pixel, as the reference sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PixelSurface {
    /// Where the AO rays start: the hit point pushed off the surface towards the camera
    /// ([`crate::raycast::Hit::spawn_origin`]).
    pub origin: Vec3,
    /// The shading normal, flipped to face the camera; the hemisphere is around it.
    pub normal: Vec3,
    /// Linear view depth (distance along the view -Z axis) of the hit, world units.
    pub view_depth: f32,
}

/// One pixel's result.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct PixelResult {
    /// `None` for sky.
    pub surface: Option<PixelSurface>,
    pub ao: f32,
    pub stderr: f32,
    /// Primary plus AO rays cast for this pixel.
    pub rays: u64,
}

/// Everything that is the same for every pixel of one image.
pub(crate) struct Integrator<'a> {
    pub caster: &'a RayCaster,
    pub camera: &'a Camera,
    pub width: u32,
    pub height: u32,
    pub settings: &'a ReferenceSettings,
    points: Vec<[f32; 2]>,
}

impl<'a> Integrator<'a> {
    pub fn new(
        caster: &'a RayCaster,
        camera: &'a Camera,
        width: u32,
        height: u32,
        settings: &'a ReferenceSettings,
    ) -> Self {
        Self {
            caster,
            camera,
            width,
            height,
            settings,
            points: hammersley(settings.rays_per_pixel),
        }
    }

    /// The primary hit through the pixel centre, clipped to the view volume like the
    /// rasteriser clips (view depth in [near, far]), nearest triangle of either facing.
    pub fn surface(&self, x: u32, y: u32) -> Option<PixelSurface> {
        self.primary(x, y).map(|(surface, _)| surface)
    }

    /// [`Integrator::surface`] together with the ray caster's hit, for the estimators that
    /// need more of the surface than its position and normal (its albedo).
    pub fn primary(&self, x: u32, y: u32) -> Option<(PixelSurface, Hit)> {
        let view_ray = self.camera.primary_ray_view(x, y, self.width, self.height);
        let ray = self.camera.primary_ray_world(x, y, self.width, self.height);
        // View depth grows along the ray by this factor (the cosine to the view axis).
        let depth_per_t = match self.camera.projection {
            Projection::Perspective { .. } => -view_ray.dir.z,
            Projection::Orthographic { .. } => 1.0,
        };
        if depth_per_t.is_nan() || depth_per_t <= 0.0 {
            return None;
        }
        let t_min = self.camera.near().max(0.0) / depth_per_t;
        let t_max = self.camera.far() / depth_per_t;
        let hit = self.caster.nearest_between(ray.origin, ray.dir, t_min, t_max)?;
        let toward_camera = -ray.dir;
        let normal = if hit.shading_normal.dot(toward_camera) < 0.0 {
            -hit.shading_normal
        } else {
            hit.shading_normal
        };
        let surface = PixelSurface {
            origin: hit.spawn_origin(toward_camera),
            normal,
            view_depth: hit.t * depth_per_t,
        };
        Some((surface, hit))
    }

    /// N, the hemisphere rays per pixel.
    pub fn ray_count(&self) -> usize {
        self.points.len()
    }

    /// AO ray `i` of pixel (x, y) leaving `surface`.
    pub fn ray_direction(&self, x: u32, y: u32, frame: &Frame, i: usize) -> Vec3 {
        let rotation = pixel_rotation(x, y, self.settings.seed);
        direction(&self.points, i, rotation, self.settings.variant, frame)
    }

    pub fn pixel(&self, x: u32, y: u32) -> PixelResult {
        let Some(surface) = self.surface(x, y) else {
            return PixelResult::SKY;
        };
        let unoccluded = self.cast(x, y, &surface, |_, _, _| {});
        PixelResult::of_surface(surface, unoccluded, self.points.len())
    }

    /// Casts the N hemisphere rays of pixel (x, y) from `surface` and returns how many leave
    /// the near field unoccluded; `each(w, occluded, field)` sees every ray, so that other
    /// estimators (bent normals, directional occlusion) share the rays and the occlusion
    /// decisions of k_A instead of casting their own.
    #[inline]
    pub fn cast(
        &self,
        x: u32,
        y: u32,
        surface: &PixelSurface,
        mut each: impl FnMut(Vec3, bool, &NearField<'_>),
    ) -> usize {
        let frame = Frame::around(surface.normal);
        let rotation = pixel_rotation(x, y, self.settings.seed);
        let radius = self.settings.radius;
        // All N rays leave one point and reach at most R: collect what they can hit once.
        let field = self.caster.near_field(surface.origin, radius);
        (0..self.points.len())
            .filter(|&i| {
                let w = direction(&self.points, i, rotation, self.settings.variant, &frame);
                let occluded = field.occluded(w, 0.0, radius);
                each(w, occluded, &field);
                !occluded
            })
            .count()
    }
}

impl PixelResult {
    /// A pixel whose primary ray hits nothing: AO 1, no error, one ray.
    pub const SKY: PixelResult = PixelResult {
        surface: None,
        ao: 1.0,
        stderr: 0.0,
        rays: 1,
    };

    /// k = unoccluded / n with its binomial standard error sqrt(k (1 - k) / n).
    pub fn of_surface(surface: PixelSurface, unoccluded: usize, n: usize) -> Self {
        let k = unoccluded as f64 / n as f64;
        PixelResult {
            surface: Some(surface),
            ao: k as f32,
            stderr: (k * (1.0 - k) / n as f64).sqrt() as f32,
            rays: 1 + n as u64,
        }
    }
}
